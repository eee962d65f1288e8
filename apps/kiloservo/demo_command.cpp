// SPDX-License-Identifier: MIT
// kiloservo demo: the default job — the real-time loop against the virtual GigE Vision camera and
// its simulated stage on the embedded default scene for a few seconds, a summary table on the
// terminal, and the report directory (summary.json, log.csv, time.png). Like `run`, it asks for
// SCHED_FIFO (the loop, the camera and Aravis' receiving thread), locked memory and a CPU each for
// the loop and the camera, and warns where that is not permitted.
#include "command.hpp"

namespace kiloservo::apps {

Command add_demo_command(CLI::App& parent) {
  auto job = std::make_shared<RunJob>();
  job->command = "demo";
  job->camera = "virtual";
  job->duration_s = 3.0;
  job->report = "kiloservo-demo";
  job->table = true;
  auto* app = parent.add_subcommand(
      "demo", "run the loop on the virtual camera and simulated stage for a few seconds");
  add_run_options(app, *job);
  return {app, [job] { return run_loop_job(*job); }};
}

}  // namespace kiloservo::apps
