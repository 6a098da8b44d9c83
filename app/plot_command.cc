#include "app/plot_command.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <stdexcept>

#include "common/kv.h"
#include "app/run_config.h"

namespace macmappo::app {
namespace {

namespace fs = std::filesystem;

struct PlotFlags {
  std::vector<std::string> runs;
  std::string out;
  std::string metric = "train_return";
  std::string x = "env_steps";
  std::string band = "std";
  std::string title;
};

struct Curve {
  std::vector<double> x, y;
};

// Column `name` of RUN/metrics.csv against column `x`; rows with an empty value are skipped.
Curve ReadCurve(const fs::path& run, const std::string& x, const std::string& name) {
  std::ifstream in(run / "metrics.csv");
  if (!in) throw std::invalid_argument(run.string() + ": no metrics.csv (is it a run directory?)");
  std::string header;
  std::getline(in, header);
  std::vector<std::string> cols;
  std::stringstream hs(header);
  for (std::string c; std::getline(hs, c, ',');) cols.push_back(c);
  const auto index_of = [&](const std::string& c) {
    const auto it = std::find(cols.begin(), cols.end(), c);
    if (it == cols.end()) {
      throw std::invalid_argument("metric '" + c + "' is not a column of " + (run / "metrics.csv").string() +
                                  " (columns: " + common::Join(cols) + ")");
    }
    return static_cast<size_t>(it - cols.begin());
  };
  const size_t xi = index_of(x), yi = index_of(name);
  Curve c;
  for (std::string line; std::getline(in, line);) {
    std::vector<std::string> cells;
    std::stringstream ls(line);
    for (std::string cell; std::getline(ls, cell, ',');) cells.push_back(cell);
    if (cells.size() <= std::max(xi, yi) || cells[xi].empty() || cells[yi].empty()) continue;
    c.x.push_back(std::strtod(cells[xi].c_str(), nullptr));
    c.y.push_back(std::strtod(cells[yi].c_str(), nullptr));
  }
  return c;
}

// A config value as a label shows it: numbers in their shortest round form (config.txt writes
// doubles with 17 digits, 0.2 as 0.20000000000000001), anything else as it is.
std::string ShortNumber(const std::string& v) {
  char* end = nullptr;
  const double d = std::strtod(v.c_str(), &end);
  if (v.empty() || end != v.c_str() + v.size() || !std::isfinite(d)) return v;
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.6g", d);
  return buf;
}

// The run's settings without those that differ between seeds of one experiment.
common::KeyValues GroupKey(const fs::path& run) {
  common::KeyValues kv;
  if (fs::exists(run / "config.txt")) ReadConfigFile((run / "config.txt").string(), kv);
  kv.erase("seed");
  kv.erase("base_seed");
  return kv;
}

// True when every setting both runs name has the same value: a key one config.txt lacks (written
// by an older binary that did not know it) does not split an experiment's seeds.
bool SameSettings(const common::KeyValues& a, const common::KeyValues& b) {
  for (const auto& [k, v] : a) {
    const auto it = b.find(k);
    if (it != b.end() && it->second != v) return false;
  }
  return true;
}

double Interp(const Curve& c, double x) {
  if (x <= c.x.front()) return c.y.front();
  for (size_t i = 1; i < c.x.size(); ++i) {
    if (x <= c.x[i]) {
      const double t = (x - c.x[i - 1]) / std::max(1e-12, c.x[i] - c.x[i - 1]);
      return c.y[i - 1] + t * (c.y[i] - c.y[i - 1]);
    }
  }
  return c.y.back();
}

int RunPlot(const PlotFlags& f) {
  if (std::system("command -v gnuplot > /dev/null 2>&1") != 0) {
    throw std::runtime_error("gnuplot is not installed (Debian package gnuplot-nox; scripts/install_deps.sh installs it)");
  }
  // group runs with the same settings (seeds aside)
  std::vector<std::pair<common::KeyValues, std::vector<Curve>>> groups;
  for (const std::string& r : f.runs) {
    const common::KeyValues key = GroupKey(r);
    Curve c = ReadCurve(r, f.x, f.metric);
    if (c.x.empty()) throw std::invalid_argument(r + ": no rows with " + f.metric);
    auto it = std::find_if(groups.begin(), groups.end(), [&](const auto& g) { return SameSettings(g.first, key); });
    if (it == groups.end()) groups.push_back({key, {std::move(c)}});
    else it->second.push_back(std::move(c));
  }
  // labels: the settings that differ between groups (or scenario and mode): scenario, mode and
  // cost_limit first, then what tells the group from its nearest neighbour (the group it differs
  // from in the fewest settings), then the rest; long labels are cut, so the key stays on the
  // canvas and the cut drops the least telling settings
  const auto differs_from = [](const common::KeyValues& a, const common::KeyValues& b, const std::string& k) {
    const auto i = a.find(k), j = b.find(k);
    return i != a.end() && j != b.end() && i->second != j->second;
  };
  const auto skipped = [](const std::string& k) { return k == "env_steps" || k == "updates"; };
  std::vector<std::string> labels;
  for (size_t gi = 0; gi < groups.size(); ++gi) {
    const auto& g = groups[gi];
    size_t nearest = gi, fewest = SIZE_MAX;
    for (size_t hi = 0; hi < groups.size(); ++hi) {
      if (hi == gi) continue;
      size_t n = 0;
      for (const auto& kv : g.first) n += !skipped(kv.first) && differs_from(g.first, groups[hi].first, kv.first);
      if (n < fewest) fewest = n, nearest = hi;
    }
    std::string first, telling, rest;
    for (const auto& [k, v] : g.first) {
      bool differs = false;
      for (const auto& h : groups) differs = differs || differs_from(g.first, h.first, k);
      if (!differs || skipped(k)) continue;
      std::string& part = (k == "scenario" || k == "mode" || k == "cost_limit") ? first
                          : nearest != gi && differs_from(g.first, groups[nearest].first, k) ? telling
                                                                                              : rest;
      part += (part.empty() ? "" : " ") + k + "=" + ShortNumber(v);
    }
    if (!telling.empty()) rest = telling + (rest.empty() ? "" : " ") + rest;
    std::string label = first + (first.empty() || rest.empty() ? "" : " ") + rest;
    constexpr size_t kMaxLabel = 90;
    if (label.size() > kMaxLabel) label = label.substr(0, kMaxLabel) + " ...";
    if (label.empty()) {
      const auto s = g.first.find("scenario"), m = g.first.find("mode");
      label = (s != g.first.end() ? s->second : "run") + " " + (m != g.first.end() ? m->second : "");
    }
    labels.push_back(label + " (" + std::to_string(g.second.size()) + " run" + (g.second.size() > 1 ? "s" : "") + ")");
  }
  // per group: mean and band on a common grid
  const fs::path tmp = fs::temp_directory_path() / ("macmappo_plot_" + std::to_string(::getpid()));
  fs::create_directories(tmp);
  std::ostringstream script;
  script << "set terminal pngcairo size 1000,600 noenhanced font 'sans,11'\n"
         << "set output '" << f.out << "'\n"
         << "set datafile separator ','\nset key left top Left reverse\nset grid\n"
         << "set xlabel '" << f.x << "'\nset ylabel '" << f.metric << "'\n"
         << "set title '" << (f.title.empty() ? f.metric : f.title) << "'\nplot ";
  for (size_t g = 0; g < groups.size(); ++g) {
    const auto& curves = groups[g].second;
    double lo = -1e300, hi = 1e300;
    for (const Curve& c : curves) {
      lo = std::max(lo, c.x.front());
      hi = std::min(hi, c.x.back());
    }
    const fs::path data = tmp / ("g" + std::to_string(g) + ".csv");
    std::ofstream d(data);
    const int n = hi > lo ? 200 : 1;
    for (int i = 0; i < n; ++i) {
      const double x = n == 1 ? lo : lo + (hi - lo) * i / (n - 1);
      std::vector<double> ys;
      for (const Curve& c : curves) ys.push_back(Interp(c, x));
      double mean = 0;
      for (double y : ys) mean += y;
      mean /= static_cast<double>(ys.size());
      double var = 0;
      for (double y : ys) var += (y - mean) * (y - mean);
      const double sd = std::sqrt(var / static_cast<double>(ys.size()));
      const double a = f.band == "std" ? mean - sd : *std::min_element(ys.begin(), ys.end());
      const double b = f.band == "std" ? mean + sd : *std::max_element(ys.begin(), ys.end());
      d << x << ',' << mean << ',' << a << ',' << b << '\n';
    }
    const int color = static_cast<int>(g) + 1;
    script << (g ? ", " : "") << "'" << data.string() << "' using 1:3:4 with filledcurves lc " << color
           << " fs transparent solid 0.2 notitle, '" << data.string() << "' using 1:2 with lines lc " << color
           << " lw 2 title '" << labels[g] << "'";
  }
  script << "\n";
  const fs::path gp = tmp / "plot.gp";
  std::ofstream(gp) << script.str();
  const int rc = std::system(("gnuplot " + gp.string() + " 2>&1").c_str());
  fs::remove_all(tmp);
  if (rc != 0) throw std::runtime_error("gnuplot failed (exit " + std::to_string(rc) + ")");
  std::printf("wrote %s (%zu curves from %zu runs)\n", f.out.c_str(), groups.size(), f.runs.size());
  for (const std::string& l : labels) std::printf("  %s\n", l.c_str());
  return 0;
}

}  // namespace

void RegisterPlotCommand(CLI::App& app, int& exit_code) {
  auto pf = std::make_shared<PlotFlags>();
  CLI::App* plot = app.add_subcommand(
      "plot", "Learning curves from run directories (mean and band over seeds, one curve per config)");
  plot->add_option("runs", pf->runs, "Run directories (with metrics.csv and config.txt)")->required();
  plot->add_option("--out", pf->out, "Output PNG")->required();
  plot->add_option("--metric", pf->metric, "metrics.csv column for y")->capture_default_str();
  plot->add_option("--x", pf->x, "metrics.csv column for x")->capture_default_str();
  plot->add_option("--band", pf->band, "Band over seeds: std or minmax")
      ->capture_default_str()
      ->check(CLI::IsMember({"std", "minmax"}));
  plot->add_option("--title", pf->title, "Plot title (default: the metric)");
  plot->callback([pf, &exit_code] { exit_code = RunPlot(*pf); });
}

}  // namespace macmappo::app
