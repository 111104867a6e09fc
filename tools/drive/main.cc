// vtim-drive: a reference simulator client. It drives a vehicle (car, truck, 8x8 or
// a vehicle file) along a path on a vtim-server terrain through the public gRPC API
// only: the client integrates the chassis, suspensions and wheel spin; the server
// returns the tire and soil forces of every step. docs/TOOLS.md, "vtim-drive".
//   vtim-drive [--server HOST:PORT] [--vehicle car|truck|8x8|FILE] [--path line:20] ...
#include <csignal>
#include <cstdio>
#include <iostream>

#include "options.h"
#include "run.h"

int main(int argc, char** argv) {
  std::unique_ptr<CLI::App> app =
      vtim::cli::NewApp("vtim-drive", vtim::drive::kDescription, vtim::drive::kFooter);
  vtim::drive::AddOptions(app.get());
  if (const int exit = vtim::cli::Parse(app.get(), argc, argv); exit >= 0) return exit;
  vtim::drive::DriveOptions options;
  vtim::Status parsed = vtim::drive::ApplyOptions(vtim::cli::GivenOptions(*app), &options);
  if (!parsed.ok()) {
    std::cerr << "vtim-drive: " << parsed.message() << "\n(vtim-drive --help lists the options)\n";
    return vtim::cli::kUsageError;
  }
  // SIGINT and SIGTERM end the drive after its present step; the session is closed.
  std::signal(SIGINT, [](int) { vtim::drive::RequestStop(); });
  std::signal(SIGTERM, [](int) { vtim::drive::RequestStop(); });
  vtim::drive::RunSummary summary;
  vtim::Status s = vtim::drive::Run(options, options.quiet ? nullptr : stdout, &summary);
  if (!s.ok() && summary.session.empty() &&
      (s.code() == vtim::Status::Code::kInvalidArgument || s.code() == vtim::Status::Code::kNotFound)) {
    std::cerr << "vtim-drive: " << s.message() << "\n(vtim-drive --help lists the options)\n";
    return vtim::cli::kUsageError;
  }
  if (summary.steps > 0) vtim::drive::PrintSummary(summary, stdout);
  std::fflush(stdout);
  if (!s.ok()) {
    std::cerr << "vtim-drive: " << s.message() << "\n";
    return 1;
  }
  return summary.ended_by == "an interrupt" ? 130 : 0;
}
