#include "server/stream_slots.h"

namespace visa::server {

Status StreamSlots::Take(int caller, bool admin) {
  MutexLock lock(&mu_);
  int64_t& mine = per_caller_[caller];
  if (mine >= o_.per_caller) {
    return Status::ResourceExhausted(o_.rpc + ": this token already holds its share of open " +
                                     o_.what + " (" + std::to_string(o_.per_caller) + ", " +
                                     o_.per_caller_key + "); " + o_.share_way_out);
  }
  if (!admin && o_.total > 0 && non_admin_ >= o_.total) {
    if (mine == 0) per_caller_.erase(caller);
    return Status::ResourceExhausted(o_.rpc + ": " + std::to_string(o_.total) + " " + o_.what +
                                     " are open already (" + o_.total_key + "); " +
                                     o_.total_way_out);
  }
  ++mine;
  ++open_;
  if (!admin) ++non_admin_;
  return Status::Ok();
}

void StreamSlots::Give(int caller, bool admin) {
  MutexLock lock(&mu_);
  auto it = per_caller_.find(caller);
  if (it != per_caller_.end() && --it->second <= 0) per_caller_.erase(it);
  --open_;
  if (!admin) --non_admin_;
}

int64_t StreamSlots::open() const {
  MutexLock lock(&mu_);
  return open_;
}

}  // namespace visa::server
