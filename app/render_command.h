// `macmappo render`: one episode with a saved (or random) policy as an HTML replay, a GIF or a PNG.
#pragma once

#include <CLI/CLI.hpp>

namespace macmappo::app {

// Adds `render` to `app`; stores its exit code in `exit_code` when it runs.
void RegisterRenderCommand(CLI::App& app, int& exit_code);

}  // namespace macmappo::app
