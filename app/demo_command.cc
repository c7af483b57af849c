#include "app/demo_command.h"

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <random>
#include <sstream>

#include "app/process.h"
#include "cli/errors.h"
#include "cli/flags.h"
#include "core/record_json.h"

namespace visa::app {
namespace {

namespace fs = std::filesystem;

constexpr char kDemoCmd[] = "visa demo";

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

// Where a demo run reads its tools and writes everything, and the seed of its data.
struct DemoLayout {
  std::string self, gen, sim, noisy, train_demo;
  fs::path root, dataroot, crops, bank, logs, run, gallery, eval_dir, tracked;
  std::string export_path;
  int64_t seed = 7;

  DemoLayout(const std::string& tools, int64_t seed_)
      : self(SelfPath()),
        gen(tools + "/visa_gen_dataset"),
        sim(tools + "/visa_vlm_sim"),
        noisy(tools + "/visa_noisy_detections"),
        // visa_train_demo is a tool of this binary's own, installed beside it (build/bin/).
        train_demo((fs::path(self).parent_path() / "visa_train_demo").string()),
        seed(seed_) {}
  // Places everything under `out` and creates its directories.
  Status Place(const std::string& out) {
    root = fs::absolute(out);
    dataroot = root / "dataroot";
    crops = root / "crops";
    bank = root / "bank";
    logs = root / "logs";
    run = root / "run";
    gallery = root / "gallery";
    eval_dir = root / "eval";
    tracked = root / "tracked";
    export_path = (root / "audits.jsonl").string();
    std::error_code ec;
    for (const fs::path& d : {root, logs, run}) fs::create_directories(d, ec);
    if (!ec) return Status::Ok();
    std::ostringstream quoted;
    quoted << root;  // as a path prints
    return Status::Unavailable("--out: cannot create " + quoted.str() + ": " + ec.message());
  }
};

// The first tool of `r` that cannot be run ("" when all can).
std::string MissingTool(const DemoLayout& r) {
  for (const std::string& tool : {r.gen, r.sim, r.noisy, r.train_demo}) {
    if (access(tool.c_str(), X_OK) != 0) return tool;
  }
  return "";
}

// Runs each command to completion, in order; stops at the first that fails.
Status RunEach(const std::vector<std::vector<std::string>>& cmds) {
  for (const std::vector<std::string>& cmd : cmds) VISA_RETURN_IF_ERROR(RunToCompletion(cmd));
  return Status::Ok();
}

// Step 1: the synthetic dataset, unless a previous run made it.
Status GenerateDataset(const DemoLayout& r, int64_t scenes, int64_t samples, int64_t objects) {
  if (fs::exists(r.dataroot / "v1.0-trainval" / "sample_annotation.json")) {
    std::cout << "  already there (delete it to regenerate)\n";
    return Status::Ok();
  }
  return RunToCompletion({r.gen, "--out", r.dataroot.string(), "--scenes", std::to_string(scenes),
                          "--samples-per-scene", std::to_string(samples), "--objects-per-scene",
                          std::to_string(objects), "--seed", std::to_string(r.seed)});
}

// Step 2: one crop per object.
Status ExtractDemoCrops(const DemoLayout& r) {
  return RunToCompletion({r.self, "extract", "--dataroot", r.dataroot.string(), "--version",
                          "v1.0-trainval", "--split", "train", "--out", r.crops.string()});
}

// Step 5: the crops submitted to the server at `address`, and a wait for every audit.
Status SubmitAndWait(const DemoLayout& r, const std::string& address) {
  const std::string token_file = (r.run / "writer.token").string();
  return RunEach({{r.self, "submit", "--server", address, "--token-file", token_file, "--manifest",
                   (r.crops / "manifest.jsonl").string()},
                  {r.self, "progress", "--server", address, "--token-file", token_file}});
}

// Step 7: the gallery of the bank.
Status WriteDemoGallery(const DemoLayout& r) {
  return RunToCompletion({r.self, "gallery", "--bank", r.bank.string(), "--crops", r.crops.string(),
                          "--out", r.gallery.string()});
}

// The simulator as a process named `name`, and its endpoint (step 9 starts a second one).
StatusOr<Process> StartSimulator(const DemoLayout& r, const std::string& name,
                                 std::string* endpoint) {
  std::error_code ec;
  const fs::path port_file = r.run / (name + ".port");
  fs::remove(port_file, ec);
  StatusOr<Process> p = Process::Spawn(
      {r.sim, "--port", "0", "--port-file", port_file.string(), "--seed", std::to_string(r.seed),
       "--log", (r.logs / (name + "_requests.jsonl")).string(), "--prose-rate", "0.1",
       "--fenced-rate", "0.3"},
      (r.logs / (name == "sim" ? "simulator.log" : name + ".log")).string());
  if (!p.ok()) return p.status();
  StatusOr<int> port = WaitForPortFile(port_file.string(), std::chrono::seconds(30), &*p);
  if (!port.ok()) return port.status();
  *endpoint = "http://127.0.0.1:" + std::to_string(*port) + "/v1";
  return p;
}

// Step 4: the token files and the audit server auditing with `endpoint`; sets its address.
StatusOr<Process> StartServer(const DemoLayout& r, const std::string& endpoint,
                              std::string* address) {
  std::error_code ec;
  const std::string writer_token = RandomToken(), reader_token = RandomToken();
  for (const auto& [name, text] :
       std::vector<std::pair<std::string, std::string>>{{"writer.tokens", writer_token + "\n"},
                                                        {"reader.tokens", reader_token + "\n"},
                                                        {"admin.tokens", RandomToken() + "\n"},
                                                        {"writer.token", writer_token + "\n"}}) {
    VISA_RETURN_IF_ERROR(WriteFile(r.run / name, text));
    fs::permissions(r.run / name, fs::perms::owner_read | fs::perms::owner_write, ec);
  }
  fs::remove(r.run / "server.port", ec);
  StatusOr<Process> server = Process::Spawn({r.self,
                                             "serve",
                                             "--server-listen",
                                             "127.0.0.1:0",
                                             "--server-port-file",
                                             (r.run / "server.port").string(),
                                             "--bank",
                                             r.bank.string(),
                                             "--bank-shards",
                                             "1",
                                             "--vlm-endpoints",
                                             endpoint,
                                             "--vlm-model",
                                             "Qwen/Qwen3-VL-8B-Instruct",
                                             "--auth-reader-tokens-file",
                                             (r.run / "reader.tokens").string(),
                                             "--auth-writer-tokens-file",
                                             (r.run / "writer.tokens").string(),
                                             "--auth-admin-tokens-file",
                                             (r.run / "admin.tokens").string()},
                                            (r.logs / "server.log").string());
  if (!server.ok()) return server.status();
  StatusOr<int> server_port =
      WaitForPortFile((r.run / "server.port").string(), std::chrono::seconds(30), &*server);
  if (!server_port.ok()) {
    return server_port.status().WithContext("see " + (r.logs / "server.log").string());
  }
  *address = "127.0.0.1:" + std::to_string(*server_port);
  return server;
}

// Step 8: the export, the head trained with and without the audits, and the two rows.
Status TrainWithAndWithoutVisa(const DemoLayout& r) {
  VISA_RETURN_IF_ERROR(
      RunEach({{r.self, "export", "--bank", r.bank.string(), "--out", r.export_path},
               {r.train_demo, "--dataroot", r.dataroot.string(), "--audits", r.export_path,
                "--seed", std::to_string(r.seed), "--json-dir", r.eval_dir.string()}}));
  std::cout << "\nThe two rows as `visa report` prints a paper's table (one seed each here, so "
               "no deviation, and the difference is not a measured improvement):\n";
  return RunToCompletion({r.self, "report", (r.eval_dir / "head.json").string(),
                          (r.eval_dir / "head_visa.json").string(), "--baseline", "head"});
}

// Step 9, without annotations: noisy detections, their tracks, the crops of the tracks, their
// audit by a simulator of its own, and one training epoch on the tracked boxes.
Status RunTrackedPath(const DemoLayout& r) {
  std::error_code ec;
  fs::create_directories(r.tracked, ec);
  const std::string detections = (r.tracked / "results.json").string(),
                    tracks_file = (r.tracked / "tracks.json").string(),
                    tracked_manifest = (r.tracked / "crops" / "manifest.jsonl").string(),
                    tracked_export = (r.tracked / "audits.jsonl").string();
  VISA_RETURN_IF_ERROR(
      RunEach({{r.noisy,
                "--dataroot",
                r.dataroot.string(),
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
                std::to_string(r.seed)},
               {r.self, "track", "--dataroot", r.dataroot.string(), "--split", "train",
                "--detections", detections, "--out", tracks_file},
               {r.self, "extract", "--dataroot", r.dataroot.string(), "--split", "train",
                "--tracks", tracks_file, "--out", (r.tracked / "crops").string()}}));
  std::string tracked_endpoint;
  StatusOr<Process> tracked_sim = StartSimulator(r, "sim_tracked", &tracked_endpoint);
  if (!tracked_sim.ok()) return tracked_sim.status();
  Status audited =
      RunToCompletion({r.self, "audit", "--manifest", tracked_manifest, "--vlm", tracked_endpoint,
                       "--bank", (r.tracked / "bank").string(), "--bank-shards", "1"});
  tracked_sim->Terminate(std::chrono::seconds(5));
  VISA_RETURN_IF_ERROR(audited);
  return RunEach(
      {{r.self, "export", "--bank", (r.tracked / "bank").string(), "--out", tracked_export},
       {r.train_demo, "--dataroot", r.dataroot.string(), "--audits", tracked_export, "--tracks",
        tracks_file, "--epochs", "1", "--seed", std::to_string(r.seed)}});
}

// The closing lines: the run's time and where everything is.
void PrintWhereEverythingIs(const DemoLayout& r, double seconds) {
  char total[64];
  std::snprintf(total, sizeof total, "%.1f s", seconds);
  std::cout << "\nDone in " << total << ". Where everything is:\n"
            << "  dataset   " << r.dataroot.string() << "\n"
            << "  crops     " << (r.crops / "manifest.jsonl").string() << "\n"
            << "  bank      " << r.bank.string() << "   (visa stats --bank " << r.bank.string()
            << ")\n"
            << "  gallery   " << (r.gallery / "index.html").string() << "\n"
            << "  export    " << r.export_path << "\n"
            << "  eval      " << r.eval_dir.string() << "   (visa report " << r.eval_dir.string()
            << "/*.json)\n"
            << "  tracked   " << r.tracked.string() << "   (detections, tracks, crops, bank)\n"
            << "  logs      " << r.logs.string() << " (server, simulator, request log)\n";
}

}  // namespace

int RunDemo(const cli::Args& args) {
  cli::FlagSet flags(
      kDemoCmd,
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
    return cli::Fail(kDemoCmd, "--scenes: expected 1..200", cli::kExitUsage);
  }
  DemoLayout r(tools, seed);
  if (std::string tool = MissingTool(r); !tool.empty()) {
    return cli::Fail(kDemoCmd,
                     "--tools: cannot run " + tool +
                         " (build the project first: cmake --build --preset default)",
                     cli::kExitUsage);
  }
  if (Status s = r.Place(out); !s.ok()) return cli::Fail(kDemoCmd, s);
  Steps steps(9);

  steps.Begin(1, "generating a synthetic nuScenes dataset in " + r.dataroot.string());
  if (Status s = GenerateDataset(r, scenes, samples, objects); !s.ok())
    return cli::Fail(kDemoCmd, s);

  steps.Begin(2, "extracting one crop per object into " + r.crops.string());
  if (Status s = ExtractDemoCrops(r); !s.ok()) return cli::Fail(kDemoCmd, s);

  steps.Begin(3, "starting the VLM simulator (OpenAI-compatible, loopback)");
  std::string endpoint;
  StatusOr<Process> simulator = StartSimulator(r, "sim", &endpoint);
  if (!simulator.ok()) return cli::Fail(kDemoCmd, simulator.status());
  std::cout << "  " << endpoint << "\n";

  steps.Begin(4, "starting the audit server (gRPC on loopback, bearer tokens)");
  std::string address;
  StatusOr<Process> server = StartServer(r, endpoint, &address);
  if (!server.ok()) return cli::Fail(kDemoCmd, server.status());
  std::cout << "  " << address << "\n";

  steps.Begin(5, "submitting the crops and waiting for every audit");
  if (Status s = SubmitAndWait(r, address); !s.ok()) return cli::Fail(kDemoCmd, s);
  server->Terminate(std::chrono::seconds(30));
  simulator->Terminate(std::chrono::seconds(5));

  steps.Begin(6, "the paper's diagnostic tables, from the bank");
  if (Status s = RunToCompletion({r.self, "stats", "--bank", r.bank.string()}); !s.ok()) {
    return cli::Fail(kDemoCmd, s);
  }

  steps.Begin(7, "writing the gallery");
  if (Status s = WriteDemoGallery(r); !s.ok()) return cli::Fail(kDemoCmd, s);

  steps.Begin(8, "training a tiny occupancy head with and without VISA on these audits");
  if (Status s = TrainWithAndWithoutVisa(r); !s.ok()) return cli::Fail(kDemoCmd, s);

  steps.Begin(9,
              "without annotations: a noisy detector, visa track, extract --tracks, audit, "
              "one training epoch on the tracked boxes");
  if (Status s = RunTrackedPath(r); !s.ok()) return cli::Fail(kDemoCmd, s);

  PrintWhereEverythingIs(r, steps.Finish());
  return 0;
}

}  // namespace visa::app
