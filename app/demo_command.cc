#include "app/demo_command.h"

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <random>

#include "app/process.h"
#include "cli/flags.h"
#include "core/record_json.h"

namespace visa::app {
namespace {

namespace fs = std::filesystem;

std::string SelfPath() {
  std::error_code ec;
  fs::path p = fs::read_symlink("/proc/self/exe", ec);
  return ec ? std::string("visa") : p.string();
}

// The tools of sim/ (dataset generator, simulator) are built and installed beside the visa
// binary: build/bin/ or <prefix>/bin/.
std::string DefaultToolsDir() { return fs::path(SelfPath()).parent_path().string(); }

std::string RandomToken() {
  std::random_device rd;
  std::string t;
  static const char kHex[] = "0123456789abcdef";
  for (int i = 0; i < 40; ++i) t += kHex[rd() % 16];
  return t;
}

Status WriteFile(const fs::path& path, const std::string& text) {
  std::ofstream f(path);
  f << text;
  if (!f) return Status::Unavailable("cannot write " + path.string());
  return Status::Ok();
}

// The numbered steps, each ended with the time it took ("  took 12.3 s"), and the total.
class Steps {
 public:
  explicit Steps(int of) : of_(of), began_(Clock::now()), step_began_(began_) {}
  void Begin(int n, const std::string& what) {
    EndStep();
    std::cout << "\n[" << n << "/" << of_ << "] " << what << std::endl;
    step_began_ = Clock::now();
    open_ = true;
  }
  // Ends the last step; returns the whole run's time in seconds.
  double Finish() {
    EndStep();
    return Seconds(began_);
  }

 private:
  using Clock = std::chrono::steady_clock;
  static double Seconds(Clock::time_point since) {
    return std::chrono::duration<double>(Clock::now() - since).count();
  }
  void EndStep() {
    if (!open_) return;
    char b[64];
    std::snprintf(b, sizeof b, "  took %.1f s", Seconds(step_began_));
    std::cout << b << std::endl;
    open_ = false;
  }

  const int of_;
  const Clock::time_point began_;
  Clock::time_point step_began_;
  bool open_ = false;
};

}  // namespace

int RunDemo(const cli::Args& args) {
  cli::FlagSet flags(
      "visa demo",
      "Runs the whole job end to end on generated data: dataset, crops, VLM simulator, audit "
      "server, submit, progress, the paper's tables, the gallery. Reruns resume.",
      "visa demo --out visa-demo --scenes 6");
  std::string out = "visa-demo", tools = DefaultToolsDir();
  int64_t scenes = 6, samples = 8, objects = 12, seed = 7;
  flags.String("out", &out, "where everything goes");
  flags.String("tools", &tools,
               "directory of visa_gen_dataset, visa_vlm_sim and visa_noisy_detections");
  flags.Int("scenes", &scenes, "scenes to generate");
  flags.Int("samples-per-scene", &samples, "key frames per scene");
  flags.Int("objects-per-scene", &objects, "objects per scene");
  flags.Int("seed", &seed, "seed of the dataset and the simulator");
  if (int rc = flags.ParseOrExit(args); rc >= 0) return rc;
  if (scenes < 1 || scenes > 200) {
    std::cerr << "visa demo: --scenes: expected 1..200\n";
    return 2;
  }
  const std::string self = SelfPath();
  const std::string gen = tools + "/visa_gen_dataset", sim = tools + "/visa_vlm_sim",
                    noisy = tools + "/visa_noisy_detections";
  // visa_train_demo is a tool of this binary's own, installed beside it (build/bin/).
  const std::string train_demo = (fs::path(self).parent_path() / "visa_train_demo").string();
  for (const std::string& tool : {gen, sim, noisy, train_demo}) {
    if (access(tool.c_str(), X_OK) != 0) {
      std::cerr << "visa demo: --tools: cannot run " << tool
                << " (build the project first: cmake --build --preset default)\n";
      return 2;
    }
  }
  const fs::path root = fs::absolute(out);
  const fs::path dataroot = root / "dataroot", crops = root / "crops", bank = root / "bank",
                 logs = root / "logs", run = root / "run", gallery = root / "gallery";
  std::error_code ec;
  for (const fs::path& d : {root, logs, run}) fs::create_directories(d, ec);
  if (ec) {
    std::cerr << "visa demo: --out: cannot create " << root << ": " << ec.message() << "\n";
    return 1;
  }
  auto fail = [](const Status& s) {
    std::cerr << "visa demo: " << s.message() << "\n";
    return 1;
  };
  const int kSteps = 9;
  Steps steps(kSteps);

  steps.Begin(1, "generating a synthetic nuScenes dataset in " + dataroot.string());
  if (fs::exists(dataroot / "v1.0-trainval" / "sample_annotation.json")) {
    std::cout << "  already there (delete it to regenerate)\n";
  } else {
    Status s =
        RunToCompletion({gen, "--out", dataroot.string(), "--scenes", std::to_string(scenes),
                         "--samples-per-scene", std::to_string(samples), "--objects-per-scene",
                         std::to_string(objects), "--seed", std::to_string(seed)});
    if (!s.ok()) return fail(s);
  }

  steps.Begin(2, "extracting one crop per object into " + crops.string());
  if (Status s = RunToCompletion({self, "extract", "--dataroot", dataroot.string(), "--version",
                                  "v1.0-trainval", "--split", "train", "--out", crops.string()});
      !s.ok()) {
    return fail(s);
  }

  steps.Begin(3, "starting the VLM simulator (OpenAI-compatible, loopback)");
  // The simulator as a process named `name`, and its endpoint (step 9 starts a second one).
  auto start_simulator = [&](const std::string& name, std::string* endpoint) -> StatusOr<Process> {
    const fs::path port_file = run / (name + ".port");
    fs::remove(port_file, ec);
    StatusOr<Process> p =
        Process::Spawn({sim, "--port", "0", "--port-file", port_file.string(), "--seed",
                        std::to_string(seed), "--log", (logs / (name + "_requests.jsonl")).string(),
                        "--prose-rate", "0.1", "--fenced-rate", "0.3"},
                       (logs / (name == "sim" ? "simulator.log" : name + ".log")).string());
    if (!p.ok()) return p.status();
    StatusOr<int> port = WaitForPortFile(port_file.string(), std::chrono::seconds(30), &*p);
    if (!port.ok()) return port.status();
    *endpoint = "http://127.0.0.1:" + std::to_string(*port) + "/v1";
    return p;
  };
  std::string endpoint;
  StatusOr<Process> simulator = start_simulator("sim", &endpoint);
  if (!simulator.ok()) return fail(simulator.status());
  std::cout << "  " << endpoint << "\n";

  steps.Begin(4, "starting the audit server (gRPC on loopback, bearer tokens)");
  const std::string writer_token = RandomToken(), reader_token = RandomToken();
  for (const auto& [name, text] :
       std::vector<std::pair<std::string, std::string>>{{"writer.tokens", writer_token + "\n"},
                                                        {"reader.tokens", reader_token + "\n"},
                                                        {"admin.tokens", RandomToken() + "\n"},
                                                        {"writer.token", writer_token + "\n"}}) {
    if (Status s = WriteFile(run / name, text); !s.ok()) return fail(s);
    fs::permissions(run / name, fs::perms::owner_read | fs::perms::owner_write, ec);
  }
  fs::remove(run / "server.port", ec);
  StatusOr<Process> server = Process::Spawn({self,
                                             "serve",
                                             "--server-listen",
                                             "127.0.0.1:0",
                                             "--server-port-file",
                                             (run / "server.port").string(),
                                             "--bank",
                                             bank.string(),
                                             "--bank-shards",
                                             "1",
                                             "--vlm-endpoints",
                                             endpoint,
                                             "--vlm-model",
                                             "Qwen/Qwen3-VL-8B-Instruct",
                                             "--auth-reader-tokens-file",
                                             (run / "reader.tokens").string(),
                                             "--auth-writer-tokens-file",
                                             (run / "writer.tokens").string(),
                                             "--auth-admin-tokens-file",
                                             (run / "admin.tokens").string()},
                                            (logs / "server.log").string());
  if (!server.ok()) return fail(server.status());
  StatusOr<int> server_port =
      WaitForPortFile((run / "server.port").string(), std::chrono::seconds(30), &*server);
  if (!server_port.ok()) {
    return fail(server_port.status().WithContext("see " + (logs / "server.log").string()));
  }
  const std::string address = "127.0.0.1:" + std::to_string(*server_port);
  std::cout << "  " << address << "\n";

  steps.Begin(5, "submitting the crops and waiting for every audit");
  const std::string token_file = (run / "writer.token").string();
  if (Status s = RunToCompletion({self, "submit", "--server", address, "--token-file", token_file,
                                  "--manifest", (crops / "manifest.jsonl").string()});
      !s.ok()) {
    return fail(s);
  }
  if (Status s =
          RunToCompletion({self, "progress", "--server", address, "--token-file", token_file});
      !s.ok()) {
    return fail(s);
  }
  server->Terminate(std::chrono::seconds(30));
  simulator->Terminate(std::chrono::seconds(5));

  steps.Begin(6, "the paper's diagnostic tables, from the bank");
  if (Status s = RunToCompletion({self, "stats", "--bank", bank.string()}); !s.ok()) {
    return fail(s);
  }

  steps.Begin(7, "writing the gallery");
  if (Status s = RunToCompletion({self, "gallery", "--bank", bank.string(), "--crops",
                                  crops.string(), "--out", gallery.string()});
      !s.ok()) {
    return fail(s);
  }

  steps.Begin(8, "training a tiny occupancy head with and without VISA on these audits");
  const std::string export_path = (root / "audits.jsonl").string();
  if (Status s = RunToCompletion({self, "export", "--bank", bank.string(), "--out", export_path});
      !s.ok()) {
    return fail(s);
  }
  const fs::path eval_dir = root / "eval";
  if (Status s =
          RunToCompletion({train_demo, "--dataroot", dataroot.string(), "--audits", export_path,
                           "--seed", std::to_string(seed), "--json-dir", eval_dir.string()});
      !s.ok()) {
    return fail(s);
  }
  std::cout << "\nThe two rows as `visa report` prints a paper's table (one seed each here, so "
               "no deviation, and the difference is not a measured improvement):\n";
  if (Status s = RunToCompletion({self, "report", (eval_dir / "head.json").string(),
                                  (eval_dir / "head_visa.json").string(), "--baseline", "head"});
      !s.ok()) {
    return fail(s);
  }

  steps.Begin(9,
              "without annotations: a noisy detector, visa track, extract --tracks, audit, "
              "one training epoch on the tracked boxes");
  const fs::path tracked = root / "tracked";
  fs::create_directories(tracked, ec);
  const std::string detections = (tracked / "results.json").string(),
                    tracks_file = (tracked / "tracks.json").string(),
                    tracked_manifest = (tracked / "crops" / "manifest.jsonl").string(),
                    tracked_export = (tracked / "audits.jsonl").string();
  for (const std::vector<std::string>& cmd : std::vector<std::vector<std::string>>{
           {noisy,
            "--dataroot",
            dataroot.string(),
            "--split",
            "train",
            "--out",
            detections,
            "--center-sigma",
            "0.25",
            "--size-sigma",
            "0.05",
            "--yaw-sigma",
            "0.05",
            "--velocity-sigma",
            "0.3",
            "--miss-rate",
            "0.1",
            "--false-positives",
            "0.5",
            "--confusion-rate",
            "0.05",
            "--seed",
            std::to_string(seed)},
           {self, "track", "--dataroot", dataroot.string(), "--split", "train", "--detections",
            detections, "--out", tracks_file},
           {self, "extract", "--dataroot", dataroot.string(), "--split", "train", "--tracks",
            tracks_file, "--out", (tracked / "crops").string()}}) {
    if (Status s = RunToCompletion(cmd); !s.ok()) return fail(s);
  }
  std::string tracked_endpoint;
  StatusOr<Process> tracked_sim = start_simulator("sim_tracked", &tracked_endpoint);
  if (!tracked_sim.ok()) return fail(tracked_sim.status());
  Status audited =
      RunToCompletion({self, "audit", "--manifest", tracked_manifest, "--vlm", tracked_endpoint,
                       "--bank", (tracked / "bank").string(), "--bank-shards", "1"});
  tracked_sim->Terminate(std::chrono::seconds(5));
  if (!audited.ok()) return fail(audited);
  for (const std::vector<std::string>& cmd : std::vector<std::vector<std::string>>{
           {self, "export", "--bank", (tracked / "bank").string(), "--out", tracked_export},
           {train_demo, "--dataroot", dataroot.string(), "--audits", tracked_export, "--tracks",
            tracks_file, "--epochs", "1", "--seed", std::to_string(seed)}}) {
    if (Status s = RunToCompletion(cmd); !s.ok()) return fail(s);
  }

  char total[64];
  std::snprintf(total, sizeof total, "%.1f s", steps.Finish());
  std::cout << "\nDone in " << total << ". Where everything is:\n"
            << "  dataset   " << dataroot.string() << "\n"
            << "  crops     " << (crops / "manifest.jsonl").string() << "\n"
            << "  bank      " << bank.string() << "   (visa stats --bank " << bank.string() << ")\n"
            << "  gallery   " << (gallery / "index.html").string() << "\n"
            << "  export    " << export_path << "\n"
            << "  eval      " << eval_dir.string() << "   (visa report " << eval_dir.string()
            << "/*.json)\n"
            << "  tracked   " << tracked.string() << "   (detections, tracks, crops, bank)\n"
            << "  logs      " << logs.string() << " (server, simulator, request log)\n";
  return 0;
}

}  // namespace visa::app
