// How many streams of one kind (SubmitCrops, WatchProgress) each caller holds open: a share per
// token, so that one client cannot take every slot, and a total for the non-admin callers.
//
//   StreamSlots slots({"SubmitCrops", "streams", 8, "limits.max_submit_streams", 4,
//                      "limits.max_submit_streams_per_token", "finish one of them first",
//                      "retry when one has finished"});
//   Status s = slots.Take(caller, admin);   // RESOURCE_EXHAUSTED naming the limit and the way out
//   ...
//   slots.Give(caller, admin);               // once per successful Take, when the stream ends
//
// An admin's streams count against its token's share only, never against the total: when
// writers hold every slot, an admin still gets in. `caller` is TokenTable::Authorize's (every
// anonymous caller of allow_unauthenticated is one caller). Thread safety: all methods may be
// called from any thread.
#ifndef VISA_SERVER_STREAM_SLOTS_H_
#define VISA_SERVER_STREAM_SLOTS_H_

#include <cstdint>
#include <map>
#include <string>

#include "core/mutex.h"
#include "core/status.h"

namespace visa::server {

class StreamSlots {
 public:
  struct Options {
    std::string rpc;        // "SubmitCrops"
    std::string what;       // "streams", "watchers"
    int64_t total = 0;      // non-admin streams at once; 0 = no total
    std::string total_key;  // "limits.max_submit_streams"
    int64_t per_caller = 1;
    std::string per_caller_key;  // "limits.max_submit_streams_per_token"
    std::string share_way_out;   // what a caller refused for its share does
    std::string total_way_out;   // and one refused for the total
  };
  explicit StreamSlots(Options options) : o_(std::move(options)) {}

  Status Take(int caller, bool admin) VISA_EXCLUDES(mu_);
  void Give(int caller, bool admin) VISA_EXCLUDES(mu_);
  int64_t open() const VISA_EXCLUDES(mu_);  // streams held now, admins' included

 private:
  const Options o_;
  mutable Mutex mu_;
  std::map<int, int64_t> per_caller_ VISA_GUARDED_BY(mu_);
  int64_t non_admin_ VISA_GUARDED_BY(mu_) = 0;
  int64_t open_ VISA_GUARDED_BY(mu_) = 0;
};

}  // namespace visa::server

#endif  // VISA_SERVER_STREAM_SLOTS_H_
