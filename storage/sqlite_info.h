// Facts about the SQLite library the bank is built on. storage/ is the only folder that
// includes sqlite3.h; other components ask here.
#ifndef VISA_STORAGE_SQLITE_INFO_H_
#define VISA_STORAGE_SQLITE_INFO_H_

#include <string>

namespace visa::storage {

// The version of the SQLite library linked at run time, e.g. "3.40.1".
std::string SqliteVersion();

}  // namespace visa::storage

#endif  // VISA_STORAGE_SQLITE_INFO_H_
