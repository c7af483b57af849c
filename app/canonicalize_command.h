// `visa canonicalize`: runs core's extraction and canonicalization on raw model answers from
// stdin and prints the canonical audit, its status, repairs and error as JSON. The tool to reach
// for when an audit in the bank looks wrong: paste its raw_response and see every rule applied.
//
//   echo '```json {"nuScenes_class": "Lorry", ...} ```' | visa canonicalize
//   visa export ... | visa canonicalize --jsonl        (re-checks every raw_response)
//
// With --jsonl each input line is one JSON object holding the answer as "content" (with an
// optional "finish_reason"), or an audit export line ("raw_response", "finish_reason",
// "audit_key"), or an OpenAI-style chat completion ("choices"[0].message.content). Output: one
// JSON line per input line. An unreadable line is reported on stderr by number and skipped; the
// exit status is then 1. Thread safety: not thread safe (process-level I/O).
#ifndef VISA_APP_CANONICALIZE_COMMAND_H_
#define VISA_APP_CANONICALIZE_COMMAND_H_

#include "cli/command.h"

namespace visa::app {

int RunCanonicalize(const cli::Args& args);

}  // namespace visa::app

#endif  // VISA_APP_CANONICALIZE_COMMAND_H_
