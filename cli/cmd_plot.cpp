// phonenav plot KIND [ARGS...]: runs /usr/bin/python3 tools/plot_KIND.py ARGS (matplotlib; PNG by default, SVG with
// --svg). KIND: trajectory (Fig. 2), speed (Fig. 3), montecarlo (Fig. 4), outage (Fig. 5), mount (one trip's mount
// estimate with its 3-sigma band and the hypothesis weights), or any other tools/plot_KIND.py. `phonenav plot KIND
// --help` shows the script's options.
//
// tools/ is found through $PHONENAV_SOURCE_DIR, else upward from the executable, else upward from the current
// folder; the interpreter is $PHONENAV_PYTHON or /usr/bin/python3 (Debian's numpy and matplotlib).
#include <sys/wait.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <iostream>

#include "commands.hpp"
#include "phonenav/studies.hpp"

namespace phonenav::cli {
namespace {

const char* const kKinds[] = {"trajectory", "speed", "montecarlo", "outage", "mount"};

struct PlotArgs {
  std::string kind;
};

int plot_cmd(const PlotArgs& a, const std::vector<std::string>& rest) {
  // Any tools/plot_KIND.py is a kind (other tools add their own); KIND is a plain name.
  bool plain = !a.kind.empty() && a.kind != "common";
  for (char c : a.kind) plain = plain && (std::islower(static_cast<unsigned char>(c)) || std::isdigit(static_cast<unsigned char>(c)) || c == '_');
  const std::string script = plain ? studies::find_project_path("tools/plot_" + a.kind + ".py") : "";
  if (!plain || (script.empty() && !studies::find_project_path("tools/plot_common.py").empty())) {
    std::cerr << "phonenav plot: unknown kind \"" << a.kind << "\" (";
    for (const char* k : kKinds) std::cerr << k << (std::strcmp(k, "mount") ? ", " : "");
    std::cerr << ", or any tools/plot_KIND.py)\n";
    return kUsage;
  }
  if (script.empty()) {
    std::cerr << "phonenav plot: tools/plot_" << a.kind
              << ".py not found (set PHONENAV_SOURCE_DIR to the phonenav source folder)\n";
    return kInput;
  }
  const char* py_env = std::getenv("PHONENAV_PYTHON");
  const std::string python = py_env && *py_env ? py_env : "/usr/bin/python3";
  std::vector<std::string> argv_s = {python, script};
  argv_s.insert(argv_s.end(), rest.begin(), rest.end());
  std::vector<char*> argv;
  for (auto& s : argv_s) argv.push_back(s.data());
  argv.push_back(nullptr);
  std::cout.flush();
  const pid_t pid = ::fork();
  if (pid < 0) {
    std::cerr << "phonenav plot: fork failed: " << std::strerror(errno) << "\n";
    return kOutput;
  }
  if (pid == 0) {
    ::execv(python.c_str(), argv.data());
    std::fprintf(stderr, "phonenav plot: cannot run %s: %s\n", python.c_str(), std::strerror(errno));
    ::_exit(127);
  }
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) {
      std::cerr << "phonenav plot: waitpid failed: " << std::strerror(errno) << "\n";
      return kOutput;
    }
  }
  if (WIFEXITED(status)) {
    // The scripts use the CLI's codes: 2 usage (argparse), 3 input error, 5 output error; 1 is an uncaught error.
    const int c = WEXITSTATUS(status);
    if (c == 127) return kInput;
    return c <= kOutput ? c : kOutput;
  }
  std::cerr << "phonenav plot: the plotting script was killed\n";
  return kOutput;
}

Registrar reg_plot("plot", [](CLI::App& app, int* rc) {
  static PlotArgs args;  // lives as long as the process (no leak for LeakSanitizer)
  auto* a = &args;
  CLI::App* s = app.add_subcommand(
      "plot", "Figures (matplotlib): trajectory, speed, montecarlo, outage, mount; `plot KIND --help` for options");
  s->add_option("kind", a->kind, "trajectory | speed | montecarlo | outage | mount")->required();
  s->prefix_command();  // everything after KIND goes to the script unchanged
  s->set_help_flag();   // so `phonenav plot KIND --help` reaches the script
  s->callback([a, rc, s] { *rc = plot_cmd(*a, s->remaining()); });
});

}  // namespace
}  // namespace phonenav::cli
