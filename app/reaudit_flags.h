// The re-audit policy's two flags (--reaudit-below, --reaudit-max-views), declared once for
// `visa audit` and `visa serve`. Their help is the serve configuration's (server/serve_config.h,
// keys reaudit.below_reliability and reaudit.max_views), so the two commands and the TOML file
// say the same thing.
//
//   double below = 0;  int64_t max_views = kMaxViews;
//   DeclareReauditFlags(&flags, &below, &max_views, /*with_config_keys=*/false);
//
// The defaults shown are the variables' values at the call. Thread safety: not thread safe.
#ifndef VISA_APP_REAUDIT_FLAGS_H_
#define VISA_APP_REAUDIT_FLAGS_H_

#include <cstdint>
#include <string_view>

#include "cli/flags.h"

namespace visa::app {

// Declares --reaudit-below (into *below) and --reaudit-max-views (into *max_views); with
// `with_config_keys` each help ends with its TOML key in brackets, as every `visa serve` flag's.
void DeclareReauditFlags(cli::FlagSet* flags, double* below, int64_t* max_views,
                         bool with_config_keys);

// Whether a serve option (its TOML key) is one of the two DeclareReauditFlags declares.
bool IsReauditOption(std::string_view key);

}  // namespace visa::app

#endif  // VISA_APP_REAUDIT_FLAGS_H_
