// `visa extract`: nuScenes dataroot -> crops (JPEG) + crop manifest (JSONL of CropRecord).
//
//   visa extract --dataroot /data/nuscenes --version v1.0-trainval --split train --out crops/
//
// Loads the split's scenes (or --scenes FILE), plans one crop per object (--select best |
// random | largest), and writes them with a progress bar; Ctrl-C stops at a safe point and a
// rerun resumes. The run's settings are kept in <out>/extract.json once the manifest holds a
// crop (a run that fails before its first crop binds nothing); a rerun with different
// selection settings into the same directory is refused, naming each setting that differs.
#ifndef VISA_APP_EXTRACT_COMMAND_H_
#define VISA_APP_EXTRACT_COMMAND_H_

#include "cli/command.h"

namespace visa::app {

int RunExtract(const cli::Args& args);

}  // namespace visa::app

#endif  // VISA_APP_EXTRACT_COMMAND_H_
