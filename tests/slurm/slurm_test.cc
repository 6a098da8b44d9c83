// The shipped Slurm batch script (deploy/slurm/macmappo.sbatch) against a real one-node Slurm
// started here from Debian's packages (slurmctld, slurmd, munge): every file in a temporary
// folder, ports of its own, munged with its own key and socket; root only (it skips and says why
// otherwise). A run trains to its budget; a preempted run (the batch script gets the signal
// Slurm sends before the time limit) checkpoints, requeues itself and resumes with its counters.
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <thread>

#include <nlohmann/json.hpp>

#include "tests/common/child_process.h"
#include "tests/common/net_test_util.h"

namespace macmappo {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;
using testing::ChildProcess;

const fs::path kRoot = fs::path(MACMAPPO_TEST_DATA_DIR).parent_path().parent_path();
const std::string kCli = MACMAPPO_CLI_PATH;

bool Sh(const std::string& cmd) { return std::system(cmd.c_str()) == 0; }

std::string Slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// munged, slurmctld and slurmd for this machine as one node, in a temporary folder; stopped and
// removed at destruction.
class OneNodeSlurm {
 public:
  OneNodeSlurm() {
    if (::geteuid() != 0) {
      why_ = "not root (slurmd and munged run as root here)";
      return;
    }
    for (const char* tool : {"munged", "munge", "slurmctld", "slurmd", "sbatch", "scontrol", "scancel"}) {
      if (!Sh(std::string("command -v ") + tool + " > /dev/null 2>&1")) {
        why_ = std::string(tool) + " is not installed (scripts/install_deps.sh installs slurmctld, slurmd, munge)";
        return;
      }
    }
    dir_ = fs::temp_directory_path() / ("macmappo_slurm_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "state");
    fs::create_directories(dir_ / "spool");
    // munge: its own key, socket, pid, log and seed files (it forks once it is ready)
    const fs::path key = dir_ / "munge.key";
    if (!Sh("dd if=/dev/urandom of=" + key.string() + " bs=1024 count=1 2> /dev/null && chmod 0400 " + key.string()) ||
        !Sh("munged --force --key-file=" + key.string() + " --socket=" + socket().string() + " --pid-file=" +
            (dir_ / "munged.pid").string() + " --log-file=" + (dir_ / "munged.log").string() + " --seed-file=" +
            (dir_ / "munged.seed").string())) {
      why_ = "munged did not start: " + Slurp(dir_ / "munged.log");
      return;
    }
    // two free ports, let go for slurmctld and slurmd to bind
    common::HeldPortRun ports(2);
    if (ports.first() < 0) {
      failure_ = "no two consecutive free ports for slurmctld and slurmd";
      return;
    }
    const int ctld_port = ports.first(), d_port = ports.first() + 1;
    ports.Release();
    char host[256] = {};
    ::gethostname(host, sizeof(host) - 1);
    node_ = std::string(host).substr(0, std::string(host).find('.'));
    std::ofstream conf(conf_path());
    conf << "ClusterName=macmappotest\nSlurmctldHost=" << node_ << "(127.0.0.1)\n"
         << "SlurmctldPort=" << ctld_port << "\nSlurmdPort=" << d_port << "\n"
         << "SlurmUser=root\nSlurmdUser=root\nAuthType=auth/munge\nCredType=cred/munge\n"
         << "AuthInfo=socket=" << socket().string() << "\n"
         << "StateSaveLocation=" << (dir_ / "state").string() << "\nSlurmdSpoolDir=" << (dir_ / "spool").string()
         << "\nSlurmctldPidFile=" << (dir_ / "slurmctld.pid").string() << "\nSlurmdPidFile="
         << (dir_ / "slurmd.pid").string() << "\nSlurmctldLogFile=" << (dir_ / "slurmctld.log").string()
         << "\nSlurmdLogFile=" << (dir_ / "slurmd.log").string() << "\n"
         << "ProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\nMpiDefault=none\nReturnToService=2\n"
         << "SchedulerType=sched/backfill\nSelectType=select/cons_tres\nSelectTypeParameters=CR_CPU\n"
         << "JobRequeue=1\nJobCompType=jobcomp/none\nAccountingStorageType=accounting_storage/none\n"
         << "NodeName=" << node_ << " NodeAddr=127.0.0.1 CPUs=" << std::max(1L, ::sysconf(_SC_NPROCESSORS_ONLN))
         << " State=UNKNOWN\nPartitionName=test Nodes=ALL Default=YES MaxTime=INFINITE State=UP\n";
    conf.close();
    ctld_ = std::make_unique<ChildProcess>("slurmctld -D -i -f " + conf_path().string());
    slurmd_ = std::make_unique<ChildProcess>("slurmd -D -f " + conf_path().string() + " -N " + node_);
    WaitForTheNode();
  }

  ~OneNodeSlurm() {
    if (dir_.empty()) return;
    if (ctld_) {
      Sh(Env() + "scancel --full --quiet --partition=test > /dev/null 2>&1");
      WaitUntilNoJobIsLeft();
    }
    slurmd_.reset();  // SIGKILL to each daemon's process group
    ctld_.reset();
    Sh("munged --stop --socket=" + socket().string() + " > /dev/null 2>&1");
    fs::remove_all(dir_);
  }

  // Why Slurm cannot run on this machine ("" when it can): the test skips with it.
  const std::string& why() const { return why_; }
  // What went wrong when Slurm should have run but its node never came up ("" when it did).
  const std::string& failure() const { return failure_; }
  const fs::path& dir() const { return dir_; }
  // The environment prefix that points Slurm's commands at this cluster.
  std::string Env() const { return "env SLURM_CONF=" + conf_path().string() + " "; }
  // The daemons' logs, for failure messages.
  std::string Logs() const {
    return "slurmctld: " + Slurp(dir_ / "slurmctld.log") + "\nslurmd: " + Slurp(dir_ / "slurmd.log");
  }

 private:
  // Waits (bounded) until slurmd has registered the node with slurmctld. A daemon that cannot run
  // here (slurmd without a cgroup filesystem, as in a chroot) exits within a second: that is a
  // reason to skip, found at once, instead of jobs that wait for a node until their timeout.
  void WaitForTheNode() {
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (std::chrono::steady_clock::now() < until) {
      for (auto* daemon : {slurmd_.get(), ctld_.get()}) {
        if (daemon->ExitsWithin(std::chrono::milliseconds(daemon == slurmd_.get() ? 250 : 0))) {
          why_ = std::string(daemon == slurmd_.get() ? "slurmd" : "slurmctld") + " cannot run on this machine: " +
                 OneLineTail(daemon->log() + "\n" + Slurp(dir_ / (daemon == slurmd_.get() ? "slurmd.log" : "slurmctld.log")), 300);
          return;
        }
      }
      if (Sh(Env() + "sinfo -h -n " + node_ + " -o %T 2> /dev/null | grep -qx idle")) return;
    }
    failure_ = "the node did not become idle within 60 s";
  }
  // Waits (bounded: past Slurm's KillWait of 30 s) until the cancelled jobs have left the queue,
  // that is until every job step's slurmstepd has stopped its processes and ended. The daemons are
  // killed only after that: a slurmstepd still finishing a cancel outlives them, and so would the
  // learner ranks it started.
  void WaitUntilNoJobIsLeft() const {
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(45);
    while (std::chrono::steady_clock::now() < until) {
      if (Sh(Env() + "squeue -h -p test -o %i 2> /dev/null | (! grep -q .)")) return;
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
    }
  }
  // The end of a daemon's output on one line, for a skip reason.
  static std::string OneLineTail(std::string text, size_t chars) {
    while (!text.empty() && (text.back() == '\n' || text.back() == ' ')) text.pop_back();
    if (text.size() > chars) text = "..." + text.substr(text.size() - chars);
    for (char& c : text) {
      if (c == '\n') c = ' ';
    }
    return text.empty() ? "(no output)" : text;
  }

  fs::path socket() const { return dir_ / "munge.sock"; }
  fs::path conf_path() const { return dir_ / "slurm.conf"; }

  std::string why_, failure_;
  fs::path dir_;
  std::string node_;
  std::unique_ptr<ChildProcess> ctld_, slurmd_;
};

// sbatch of the shipped script with MACMAPPO_RUN_DIR=`run`, on the whole node, from the
// repository root; the rest of `args` goes to sbatch before the script, `overrides` after it.
std::string Submit(const OneNodeSlurm& s, const fs::path& run, const std::string& args, const std::string& overrides,
                   const std::string& env = "") {
  return s.Env() + env + " MACMAPPO_RUN_DIR=" + run.string() + " MACMAPPO_BIN=" + kCli + " MACMAPPO_LEARNER_CPUS=1 sbatch --chdir=" +
         kRoot.string() + " --exclusive " + args + " " + (kRoot / "deploy/slurm/macmappo.sbatch").string() + " " + overrides;
}

json ReadJson(const fs::path& p) {
  std::ifstream in(p);
  return json::parse(in);
}

// Every row of metrics.csv: update numbers 1..N with none missing or repeated.
int CheckMetricsRows(const fs::path& csv) {
  std::ifstream in(csv);
  std::string line;
  std::getline(in, line);  // header
  int expected = 1;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    EXPECT_EQ(std::stoi(line.substr(0, line.find(','))), expected) << csv;
    ++expected;
  }
  return expected - 1;
}

TEST(SlurmTest, TheBatchScriptTrainsAnArrayOfSeedsOnARealSlurm) {
  OneNodeSlurm slurm;
  if (!slurm.why().empty()) GTEST_SKIP() << slurm.why() << "; Slurm test skipped";
  ASSERT_TRUE(slurm.failure().empty()) << slurm.failure() << "\n" << slurm.Logs();
  const fs::path run = slurm.dir() / "sweep";
  // two seeds as a job array; sbatch --wait returns when both tasks ended
  ChildProcess job(Submit(slurm, run, "--wait --array=1-2 --output=" + (slurm.dir() / "job-%A_%a.out").string(),
                          "env_steps=12000 eval_every_episodes=0"));
  ASSERT_EQ(job.Finish(std::chrono::seconds(420)), 0) << job.log() << slurm.Logs();
  for (int seed : {1, 2}) {
    const fs::path dir = run / ("seed_" + std::to_string(seed));
    ASSERT_TRUE(fs::exists(dir / "accounting.json")) << dir << "\n" << slurm.Logs();
    EXPECT_GE(CheckMetricsRows(dir / "metrics.csv"), 1);
    EXPECT_NE(Slurp(dir / "config.txt").find("\nseed=" + std::to_string(seed) + "\n"), std::string::npos) << dir;
    bool checkpoint = false;
    for (const auto& e : fs::directory_iterator(dir / "checkpoints")) checkpoint |= e.path().filename().string().rfind("ckpt_", 0) == 0;
    EXPECT_TRUE(checkpoint) << dir;
    // the keys the job made: secret files 0600
    for (const char* k : {"keys/learner.key", "keys/worker.key"}) {
      EXPECT_EQ(fs::status(dir / k).permissions() & fs::perms::all, fs::perms::owner_read | fs::perms::owner_write) << k;
    }
    // the accounting reconciles: everything sent was received, nobody lost data
    const json acc = ReadJson(dir / "accounting.json");
    const json& t = acc.at("total");
    EXPECT_EQ(t.at("sent"), t.at("received")) << acc.dump();
    EXPECT_GE(acc.at("env_steps").get<int64_t>(), 12000) << acc.dump();
  }
}

TEST(SlurmTest, APreemptedJobCheckpointsRequeuesAndResumesItsCounters) {
  OneNodeSlurm slurm;
  if (!slurm.why().empty()) GTEST_SKIP() << slurm.why() << "; Slurm test skipped";
  ASSERT_TRUE(slurm.failure().empty()) << slurm.failure() << "\n" << slurm.Logs();
  const fs::path run = slurm.dir() / "preempt";
  const fs::path out = slurm.dir() / "job.out";
  ChildProcess submit(Submit(slurm, run, "--parsable --output=" + out.string(),
                             "env_steps=150000 eval_every_episodes=0 checkpoint_every=5"));
  ASSERT_EQ(submit.Finish(), 0) << submit.log();
  const std::string job_id = submit.log().substr(0, submit.log().find_first_of("\n;"));
  // once the first run has trained a while, the signal Slurm sends before the time limit
  ChildProcess first("tail -F -n +1 " + (run / ("learner-" + job_id + "-0.log")).string() + " 2> /dev/null");
  ASSERT_TRUE(first.ReadUntil("update 10 |", std::chrono::seconds(120))) << first.log() << slurm.Logs();
  ASSERT_TRUE(Sh(slurm.Env() + "scancel --batch --signal=USR1 " + job_id)) << slurm.Logs();
  ASSERT_TRUE(first.ReadUntil("learner: final checkpoint", std::chrono::seconds(60))) << first.log();
  // the requeued job (Slurm holds it about two minutes) resumes from that checkpoint and finishes
  ChildProcess second("tail -F -n +1 " + (run / ("learner-" + job_id + "-1.log")).string() + " 2> /dev/null");
  ASSERT_TRUE(second.ReadUntil("learner: resumed from", std::chrono::seconds(300))) << Slurp(out) << slurm.Logs();
  ASSERT_TRUE(second.ReadUntil("learner: accounting", std::chrono::seconds(180))) << second.log();
  // the checkpoint it stopped at is the one it resumed from, with the same counters
  const std::string stop_line = first.log().substr(first.log().find("learner: stopping (interrupted) at update "));
  const int stopped_at = std::stoi(stop_line.substr(std::string("learner: stopping (interrupted) at update ").size()));
  EXPECT_NE(second.log().find("(update " + std::to_string(stopped_at) + ","), std::string::npos) << second.log();
  EXPECT_NE(Slurp(out).find("preempted; the learner wrote its final checkpoint; requeueing job " + job_id),
            std::string::npos) << Slurp(out);
  // one run, one record: updates 1..N without a gap or a repeat across the requeue
  ChildProcess done(slurm.Env() + "timeout 120 srun --dependency=afterany:" + job_id + " --exclusive -n1 true");
  EXPECT_EQ(done.Finish(std::chrono::seconds(150)), 0) << done.log();
  EXPECT_GT(CheckMetricsRows(run / "metrics.csv"), stopped_at);
  const json acc = ReadJson(run / "accounting.json");
  EXPECT_GE(acc.at("env_steps").get<int64_t>(), 150000) << acc.dump();
}

// A learner group in one job: two ranks on the node (MACMAPPO_LEARNERS_PER_NODE=2), each a
// `train --group` with its own worker; preempted like the job above, it checkpoints, requeues,
// and the whole group resumes from rank 0's checkpoint with the counters going on.
TEST(SlurmTest, ALearnerGroupJobTrainsIsPreemptedAndTheGroupResumes) {
  OneNodeSlurm slurm;
  if (!slurm.why().empty()) GTEST_SKIP() << slurm.why() << "; Slurm test skipped";
  ASSERT_TRUE(slurm.failure().empty()) << slurm.failure() << "\n" << slurm.Logs();
  const fs::path run = slurm.dir() / "group";
  const fs::path out = slurm.dir() / "group.out";
  ChildProcess submit(Submit(slurm, run, "--parsable --output=" + out.string(),
                             "env_steps=120000 eval_every_episodes=0 checkpoint_every=5", "MACMAPPO_LEARNERS_PER_NODE=2"));
  ASSERT_EQ(submit.Finish(), 0) << submit.log();
  const std::string job_id = submit.log().substr(0, submit.log().find_first_of("\n;"));
  ChildProcess first("tail -F -n +1 " + (run / ("rank0-" + job_id + "-0.log")).string() + " 2> /dev/null");
  ASSERT_TRUE(first.ReadUntil("rank 0 update 6 weights", std::chrono::seconds(60)))
      << first.log() << Slurp(out) << Slurp(run / ("rank0-" + job_id + "-0.log")) << "\n---\n"
      << Slurp(run / ("rank1-" + job_id + "-0.log")) << slurm.Logs();
  ASSERT_TRUE(Sh(slurm.Env() + "scancel --batch --signal=USR1 " + job_id)) << slurm.Logs();
  ASSERT_TRUE(first.ReadUntil("learner: final checkpoint", std::chrono::seconds(60)))
      << Slurp(run / ("rank0-" + job_id + "-0.log")) << Slurp(out) << slurm.Logs();
  ChildProcess second("tail -F -n +1 " + (run / ("rank0-" + job_id + "-1.log")).string() + " 2> /dev/null");
  ASSERT_TRUE(second.ReadUntil("learner: resumed from", std::chrono::seconds(300))) << Slurp(out) << slurm.Logs();
  ASSERT_TRUE(second.ReadUntil("train: done", std::chrono::seconds(180))) << second.log();
  const std::string stop_line = first.log().substr(first.log().find("learner: stopping ("));
  const size_t at = stop_line.find(") at update ");
  ASSERT_NE(at, std::string::npos) << stop_line;
  const int stopped_at = std::stoi(stop_line.substr(at + std::string(") at update ").size()));
  EXPECT_NE(second.log().find("(update " + std::to_string(stopped_at) + ","), std::string::npos) << second.log();
  EXPECT_NE(Slurp(out).find("a learner group of 2 ranks"), std::string::npos) << Slurp(out);
  EXPECT_NE(Slurp(out).find("preempted; rank 0 wrote its final checkpoint; requeueing job " + job_id), std::string::npos)
      << Slurp(out);
  // rank 1 took rank 0's state on the resume and held the same weights after every update
  const std::string rank1 = Slurp(run / ("rank1-" + job_id + "-1.log"));
  EXPECT_NE(rank1.find("holds rank 0's state: update " + std::to_string(stopped_at)), std::string::npos) << rank1;
  ChildProcess done(slurm.Env() + "timeout 120 srun --dependency=afterany:" + job_id + " --exclusive -n1 true");
  EXPECT_EQ(done.Finish(std::chrono::seconds(150)), 0) << done.log();
  EXPECT_GT(CheckMetricsRows(run / "metrics.csv"), stopped_at);
  const json acc = ReadJson(run / "accounting.json");
  EXPECT_EQ(acc.at("group_size").get<int>(), 2) << acc.dump();
  EXPECT_EQ(acc.at("ranks").size(), 2u) << acc.dump();
  EXPECT_GE(acc.at("env_steps").get<int64_t>(), 120000) << acc.dump();
  int64_t trained = 0;
  for (const auto& [r, a] : acc.at("ranks").items()) trained += a.at("env_steps_trained").get<int64_t>();
  EXPECT_EQ(trained, acc.at("env_steps").get<int64_t>() - acc.at("env_steps_start").get<int64_t>()) << acc.dump();
}

}  // namespace
}  // namespace macmappo
