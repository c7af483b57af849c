#include "server/auth.h"

#include <fstream>

namespace visa::server {

std::string_view RoleName(Role r) {
  switch (r) {
    case Role::kReader:
      return "reader";
    case Role::kWriter:
      return "writer";
    case Role::kAdmin:
      return "admin";
  }
  return "reader";
}

std::optional<Role> RoleFromName(std::string_view name) {
  for (Role r : {Role::kReader, Role::kWriter, Role::kAdmin}) {
    if (name == RoleName(r)) return r;
  }
  return std::nullopt;
}

bool ConstantTimeEquals(std::string_view a, std::string_view b) {
  size_t n = a.size() > b.size() ? a.size() : b.size();
  unsigned diff = a.size() == b.size() ? 0u : 1u;
  for (size_t i = 0; i < n; ++i) {
    unsigned char x = i < a.size() ? static_cast<unsigned char>(a[i]) : 0;
    unsigned char y = i < b.size() ? static_cast<unsigned char>(b[i]) : 0;
    diff |= static_cast<unsigned>(x ^ y);
  }
  return diff == 0;
}

Status TokenTable::Add(std::string token, Role role) {
  if (token.size() < 16 || token.size() > 512) {
    return Status::InvalidArgument("token: must be 16..512 characters, got " +
                                   std::to_string(token.size()));
  }
  for (char c : token) {
    if (c <= ' ' || c > '~') {
      return Status::InvalidArgument("token: only printable ASCII without spaces is allowed");
    }
  }
  for (Entry& e : entries_) {
    if (ConstantTimeEquals(e.token, token)) {
      if (role > e.role) e.role = role;
      return Status::Ok();
    }
  }
  entries_.push_back(Entry{std::move(token), role});
  return Status::Ok();
}

Status TokenTable::LoadFile(const std::string& path, Role role) {
  std::ifstream in(path);
  if (!in)
    return Status::NotFound(std::string(RoleName(role)) + " token file: cannot read " + path);
  std::string line;
  int n = 0, added = 0;
  while (std::getline(in, line)) {
    ++n;
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ' || line.back() == '\t')) {
      line.pop_back();
    }
    size_t start = line.find_first_not_of(" \t");
    if (start == std::string::npos || line[start] == '#') continue;
    Status s = Add(line.substr(start), role);
    if (!s.ok()) return s.WithContext(path + ":" + std::to_string(n));
    ++added;
  }
  if (added == 0) {
    return Status::InvalidArgument(std::string(RoleName(role)) + " token file " + path +
                                   ": no token in it");
  }
  return Status::Ok();
}

Status TokenTable::Authorize(std::optional<std::string_view> authorization, Role needed,
                             int* caller) const {
  if (caller != nullptr) *caller = kAnonymousCaller;
  if (allow_unauthenticated_) return Status::Ok();
  if (!authorization) {
    return Status::Unauthenticated("missing 'authorization: Bearer <token>' metadata");
  }
  std::string_view v = *authorization;
  constexpr std::string_view kBearer = "Bearer ";
  if (v.size() <= kBearer.size() || v.substr(0, kBearer.size()) != kBearer) {
    return Status::Unauthenticated("authorization metadata must be 'Bearer <token>'");
  }
  std::string_view token = v.substr(kBearer.size());
  // Compare against every entry so that the time does not tell which one matched.
  int found = -1;
  for (size_t i = 0; i < entries_.size(); ++i) {
    if (ConstantTimeEquals(entries_[i].token, token)) found = static_cast<int>(i);
  }
  if (found < 0) return Status::Unauthenticated("unknown token");
  Role have = entries_[static_cast<size_t>(found)].role;
  if (have < needed) {
    return Status::PermissionDenied("this call needs the " + std::string(RoleName(needed)) +
                                    " role; the token has " + std::string(RoleName(have)));
  }
  if (caller != nullptr) *caller = found;
  return Status::Ok();
}

}  // namespace visa::server
