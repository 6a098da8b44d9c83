// `macmappo plot`: learning curves from run directories, drawn with gnuplot.
#pragma once

#include <CLI/CLI.hpp>

namespace macmappo::app {

// Adds `plot` to `app`; stores its exit code in `exit_code` when it runs.
void RegisterPlotCommand(CLI::App& app, int& exit_code);

}  // namespace macmappo::app
