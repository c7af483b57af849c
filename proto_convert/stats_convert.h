// The bank's figures (core/bank_stats.h) as visa.v1.GetStatsResponse, GetStats' answer, and back:
// the one mapping, used by the server (ToProto) and by `visa stats --server` (StatsFromProto).
//
//   v1::GetStatsResponse pb;
//   ToProto(bank_stats, &pb);              // every figure, rates and means included
//   BankStats back = StatsFromProto(pb);   // prints as bank_stats does
//
// The message carries each group's means, not the sums behind them: StatsFromProto rebuilds
// the sums as mean x audits (counts = audits), so every count, rate and mean reads the same.
// Unknown visibility or class values and extra reliability bins are ignored.
//
// Thread safety: pure functions.
#ifndef VISA_PROTO_CONVERT_STATS_CONVERT_H_
#define VISA_PROTO_CONVERT_STATS_CONVERT_H_

#include "core/bank_stats.h"
#include "visa/v1/audit_service.pb.h"

namespace visa::proto_convert {

void ToProto(const BankStats& in, v1::GetStatsResponse* out);
BankStats StatsFromProto(const v1::GetStatsResponse& in);

}  // namespace visa::proto_convert

#endif  // VISA_PROTO_CONVERT_STATS_CONVERT_H_
