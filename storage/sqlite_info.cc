#include "storage/sqlite_info.h"

#include <sqlite3.h>

namespace visa::storage {

std::string SqliteVersion() { return sqlite3_libversion(); }

}  // namespace visa::storage
