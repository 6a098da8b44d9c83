#include "actor/worker/worker_command.h"

#include <signal.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <stdexcept>
#include <thread>
#include <vector>

#include "actor/worker/local_workers.h"
#include "common/curve.h"
#include "common/stop_signal.h"
#include "common/transport.h"

namespace macmappo::actor {
namespace {

// `worker --processes N`: this host's share of workers, N processes (0: one per core) with the
// same flags and one CURVE identity. Restarts one that dies (counted), leaves down those the
// learner stopped or that gave up on it, and on SIGINT / SIGTERM stops them all (each sends its
// goodbye) before it exits. Exit code 0 when every worker stopped cleanly, else 1.
int RunHostLauncher(const WorkerFlags& f) {
  const WorkerProcessConfig& wc = f.process;
  const int n = f.processes > 0 ? f.processes : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  std::vector<std::string> args = {
      "--connect-deadline", std::to_string(wc.connect_deadline_s), "--learner-timeout", std::to_string(wc.learner_timeout_s),
      "--flush-transitions", std::to_string(wc.flush_transitions), "--flush-ms", std::to_string(wc.flush_ms),
      "--max-pending-transitions", std::to_string(wc.max_pending_transitions), "--send-hwm",
      std::to_string(wc.transport.send_hwm)};
  if (!f.curve_secret.empty()) {
    for (const std::string& a : {std::string("--curve-secret"), f.curve_secret, std::string("--curve-server"), f.curve_server}) {
      args.push_back(a);
    }
  }
  spdlog::info("worker launcher: {} worker processes -> {}{}", n, wc.connect,
               f.curve_secret.empty() ? "" : " (CURVE key " + f.curve_secret + ")");
  common::InstallSignalHandlers();
  LocalWorkers workers(wc.connect, n, args, false, "worker launcher");
  bool failed = false;
  while (!common::g_stop.load()) {
    if (workers.ReapHost(failed) == 0) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));  // the reaping period
  }
  if (common::g_stop.load()) {
    spdlog::info("worker launcher: stopping {} worker processes", n);
    workers.SignalAll(SIGTERM);
  }
  workers.StopAll();
  spdlog::info("worker launcher: done; {} worker restarts", workers.restarts());
  return failed ? 1 : 0;
}

}  // namespace

void AddWorkerOptions(CLI::App* worker, WorkerFlags& f) {
  WorkerProcessConfig& wf = f.process;
  worker->add_option("--connect", wf.connect, "The learner's address")
      ->capture_default_str()
      ->envname("MACMAPPO_LEARNER");
  worker->add_option("--worker-id", wf.worker_id, "Worker id (-1: assigned by the learner)")->capture_default_str();
  worker->add_option("--connect-deadline", wf.connect_deadline_s, "Give up after this many seconds without the learner")
      ->capture_default_str()
      ->check(CLI::Range(0.1, 1e6));
  worker->add_option("--learner-timeout", wf.learner_timeout_s,
                     "Register again after this many seconds without a broadcast from the learner")
      ->capture_default_str()
      ->check(CLI::Range(0.5, 1e6));
  worker->add_option("--flush-transitions", wf.flush_transitions, "Push a batch at this many pending transitions")
      ->capture_default_str()
      ->check(CLI::Range(1, 10000000));
  worker->add_option("--max-pending-transitions", wf.max_pending_transitions,
                     "Bounded outgoing buffer: beyond this many unsent transitions the oldest episodes are "
                     "dropped (and counted)")
      ->capture_default_str()
      ->check(CLI::Range(int64_t{1}, int64_t{1} << 40));
  worker->add_option("--send-hwm", wf.transport.send_hwm,
                     "Batches ZeroMQ may queue toward the learner before sending blocks (then the buffer above "
                     "fills)")
      ->capture_default_str()
      ->check(CLI::Range(1, 100000));
  worker->add_option("--flush-ms", wf.flush_ms, "... or this long after the first pending episode [ms]")
      ->capture_default_str()
      ->check(CLI::Range(0, 600000));
  worker->add_option("--processes", f.processes,
                     "Host launcher: run N worker processes with these flags (0: one per core), restart one "
                     "that dies, stop all on SIGINT/SIGTERM (default: this process is the one worker)")
      ->check(CLI::Range(0, 4096));
  worker->add_option("--curve-secret", f.curve_secret, "This worker's CURVE key file (macmappo keygen)")
      ->envname("MACMAPPO_CURVE_SECRET");
  worker->add_option("--curve-server", f.curve_server, "The learner's CURVE public key file (.pub)")
      ->envname("MACMAPPO_CURVE_SERVER");
}

int RunWorkerCommand(WorkerFlags& f) {
  if (f.curve_secret.empty() != f.curve_server.empty()) {
    throw std::invalid_argument("--curve-secret and --curve-server go together (this worker's key file, and "
                                "the learner's .pub file)");
  }
  if (f.processes >= 0) {
    if (f.process.worker_id >= 0) {
      throw std::invalid_argument("--worker-id names one worker; with --processes the learner assigns each its id");
    }
    common::DeriveEndpoints(f.process.connect);  // a bad address fails here, not in every child
    if (!f.curve_secret.empty()) common::ReadCurveSecretFile(f.curve_secret);
    return RunHostLauncher(f);
  }
  if (!f.curve_secret.empty()) {
    const common::CurveKeyPair k = common::ReadCurveSecretFile(f.curve_secret);
    f.process.transport.curve.public_key = k.public_key;
    f.process.transport.curve.secret_key = k.secret_key;
    f.process.transport.curve.server_key = common::ReadCurvePublicFile(f.curve_server);
  }
  common::InstallSignalHandlers();
  return RunWorkerProcess(f.process, &common::g_stop);
}

}  // namespace macmappo::actor
