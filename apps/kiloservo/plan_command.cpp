// SPDX-License-Identifier: MIT
// kiloservo plan POINTS.csv [--method single|segments|quintic] [--rate HZ | --at T1,T2,...]
//                [--plot OUT.png]: the trajectory through the via points, sampled, on stdout.
#include <iostream>
#include <memory>

#include "command.hpp"
#include "kiloservo/traj/plan.hpp"

namespace kiloservo::apps {

Command add_plan_command(CLI::App& parent) {
  auto* app = parent.add_subcommand(
      "plan", "trajectory through via points t,position[,velocity[,acceleration]] from a CSV");
  struct Args {
    std::string points;
    std::string method = "single";
    double rate_hz = 0.0;
    std::vector<double> at;
    std::string plot;
  };
  auto args = std::make_shared<Args>();
  app->add_option("POINTS.csv", args->points, "via points: t,position[,velocity[,acceleration]]")
      ->required();
  app->add_option("--method", args->method,
                  "single (one polynomial), segments (two-point cubics) or quintic (piecewise "
                  "quintics, continuous acceleration)")
      ->capture_default_str();
  auto* rate =
      app->add_option("--rate", args->rate_hz,
                      "samples per second over the span (default 1000, at most 10001 samples)");
  auto* at = app->add_option("--at", args->at, "sample times, comma-separated")->delimiter(',');
  rate->excludes(at);
  app->add_option("--plot", args->plot, "write position, velocity and acceleration to OUT.png");
  return {app, [args, rate, at] {
            traj::PlanOptions options;
            options.points_path = args->points;
            auto method = traj::parse_plan_method(args->method);
            if (!method) return report("plan", method.error());
            options.method = *method;
            if (rate->count() > 0) options.rate_hz = args->rate_hz;
            if (at->count() > 0) options.at_s = args->at;
            options.plot_path = args->plot;
            auto out = traj::run_plan(options);
            if (!out) return report("plan", out.error());
            std::cout << out->csv;
            for (const auto& warning : out->warnings)
              std::cerr << "kiloservo plan: " << warning << '\n';
            return 0;
          }};
}

}  // namespace kiloservo::apps
