#include "vtim/cli/command_line.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <iostream>
#include <sstream>

#ifndef VTIM_VERSION
#error "VTIM_VERSION is set by tools/CMakeLists.txt from project(VERSION)"
#endif

namespace vtim::cli {
namespace {

// An unknown option's message lists the command's options when it has at most this many.
constexpr size_t kListedOptions = 12;

std::string Text(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

bool ToNumber(const std::string& text, double* out) {
  char* end = nullptr;
  *out = std::strtod(text.c_str(), &end);
  return !text.empty() && *end == '\0' && std::isfinite(*out);
}

// The long names of `command`'s options, "--db, --terrain, ...", help and version left out.
std::string OptionList(const CLI::App& command) {
  std::string list;
  for (const CLI::Option* o : command.get_options()) {
    const std::string name = o->get_name(false, true);
    if (name.find("--help") != std::string::npos || name == "--version") continue;
    for (const std::string& l : o->get_lnames()) list += (list.empty() ? "--" : ", --") + l;
  }
  return list;
}

// Help lines: descriptions start at column kNameColumn and wrap before kHelpWidth.
constexpr size_t kNameColumn = 28, kHelpWidth = 100;

// `text` on lines of at most `width` characters, broken between words; the line breaks
// it had are taken as spaces (a blank line is kept as a paragraph break).
std::string Wrap(const std::string& text, size_t width) {
  std::string out;
  size_t begin = 0;
  while (begin <= text.size()) {
    size_t end = text.find("\n\n", begin);
    if (end == std::string::npos) end = text.size();
    std::istringstream words(text.substr(begin, end - begin));
    std::string word, line;
    while (words >> word) {
      if (!line.empty() && line.size() + 1 + word.size() > width) {
        out += line + "\n";
        line.clear();
      }
      line += (line.empty() ? "" : " ") + word;
    }
    out += line;
    if (end < text.size()) out += "\n\n";
    begin = end + 2;
  }
  return out;
}

// CLI11's help with option and command descriptions wrapped to the help's width.
class WrappingFormatter : public CLI::Formatter {
 public:
  std::string make_description(const CLI::App* app) const override {
    return Wrap(app->get_description(), kHelpWidth) + "\n";
  }
  std::string make_option_desc(const CLI::Option* o) const override {
    return Wrap(o->get_description(), kHelpWidth - kNameColumn);
  }
  std::string make_subcommand(const CLI::App* sub) const override {
    std::stringstream out;
    CLI::detail::format_help(out, sub->get_display_name(true), Wrap(sub->get_description(), kHelpWidth - kNameColumn),
                             column_width_);
    return out.str();
  }
};

bool HasCommands(const CLI::App& app) {
  return !app.get_subcommands([](const CLI::App*) { return true; }).empty();
}

// The message of a parse error, in our words where CLI11's say less.
std::string Describe(const CLI::ParseError& e, const CLI::App& app, const CLI::App& chosen) {
  const std::vector<std::string> rest = app.remaining();
  if (dynamic_cast<const CLI::ExtrasError*>(&e) && !rest.empty()) {
    for (const std::string& a : rest) {
      if (a.size() > 1 && a[0] == '-') {
        // A short list helps; a long one is what --help is for.
        const std::string takes = chosen.get_options().size() <= kListedOptions ? OptionList(chosen) : "";
        return "unknown option '" + a + "'" +
               (takes.empty() ? "" : " (" + CommandName(chosen) + " takes " + takes + ")");
      }
    }
    return "unexpected argument '" + rest.front() + "'";
  }
  if (dynamic_cast<const CLI::RequiredError*>(&e) && &chosen == &app && HasCommands(app)) {
    if (!rest.empty() && rest.front()[0] != '-') return "unknown command '" + rest.front() + "'";
    return "a command is required";
  }
  if (dynamic_cast<const CLI::ArgumentMismatch*>(&e)) {  // CLI11: "--file: 1 required RASTER missing"
    const std::string what = e.what();
    const std::string flag = " was given a disallowed flag override";  // CLI11: "quiet was given ..."
    if (what.size() > flag.size() && what.compare(what.size() - flag.size(), flag.size(), flag) == 0) {
      const std::string name = what.substr(0, what.size() - flag.size());
      return (name.rfind('-', 0) == 0 ? name : "--" + name) + " is a flag: it takes no value";
    }
    const size_t colon = what.find(':');
    const CLI::Option* o = colon == std::string::npos ? nullptr : chosen.get_option_no_throw(what.substr(0, colon));
    const std::string tail = " missing";
    if (o && what.size() > tail.size() && what.compare(what.size() - tail.size(), tail.size(), tail) == 0) {
      return what.substr(0, colon) + " needs a value (" + o->get_type_name() + ")";
    }
  }
  return e.what();
}

}  // namespace

const char* Version() { return VTIM_VERSION; }

std::unique_ptr<CLI::App> NewApp(const std::string& tool, const std::string& description, const std::string& footer) {
  auto app = std::make_unique<CLI::App>(description, tool);
  app->set_help_flag("-h,--help", "print this help and exit");
  app->set_version_flag("--version", tool + " " + Version(), "print the version and exit");
  app->footer(footer);
  app->fallthrough();  // a command's --version is the program's
  // A flag given a value ("--quiet=no") is refused rather than taken as given.
  app->option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast)->disable_flag_override();
  auto formatter = std::make_shared<WrappingFormatter>();
  formatter->column_width(kNameColumn);
  app->formatter(formatter);
  return app;
}

CLI::App* AddCommand(CLI::App* app, const std::string& name, const std::string& description) {
  return app->add_subcommand(name, description);
}

std::string CommandName(const CLI::App& app) {
  std::string name = app.get_name();
  for (const CLI::App* p = app.get_parent(); p != nullptr; p = p->get_parent()) name = p->get_name() + " " + name;
  return name;
}

int Parse(CLI::App* app, int argc, char** argv) {
  try {
    app->parse(argc, argv);
    return -1;
  } catch (const CLI::CallForHelp&) {
    std::cout << app->help();
    return 0;
  } catch (const CLI::CallForAllHelp&) {
    std::cout << app->help("", CLI::AppFormatMode::All);
    return 0;
  } catch (const CLI::CallForVersion& e) {
    std::cout << e.what() << "\n";
    return 0;
  } catch (const CLI::ParseError& e) {
    const std::vector<CLI::App*> chosen = app->get_subcommands();
    const CLI::App& command = chosen.empty() ? *app : *chosen.front();
    const std::string name = CommandName(command);
    std::cerr << name << ": " << Describe(e, *app, command) << "\n(" << name << " --help lists the "
              << (&command == app && HasCommands(*app) ? "commands" : "options") << ")\n";
    return kUsageError;
  }
}

std::map<std::string, std::string> GivenOptions(const CLI::App& command) {
  std::map<std::string, std::string> given;
  for (const CLI::Option* o : command.get_options()) {
    if (o->count() == 0 || o->get_lnames().empty()) continue;
    const std::vector<std::string>& r = o->results();
    given[o->get_lnames().front()] = o->get_expected_min() == 0 || r.empty() ? "" : r.back();
  }
  return given;
}

CLI::Validator Integer(long lo, long hi) {
  return CLI::Validator(
      [lo, hi](std::string& text) -> std::string {
        char* end = nullptr;
        errno = 0;
        const long v = std::strtol(text.c_str(), &end, 10);
        if (text.empty() || *end != '\0' || errno != 0 || v < lo || v > hi) {
          return "'" + text + "' is not an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
        }
        return "";
      },
      "");
}

CLI::Validator Number(double lo, double hi, const std::string& unit) {
  return CLI::Validator(
      [lo, hi, unit](std::string& text) -> std::string {
        double v = 0;
        if (!ToNumber(text, &v) || v < lo || v > hi) {
          return "'" + text + "' is not a number in [" + Text(lo) + ", " + Text(hi) + "]" + (unit.empty() ? "" : " ") +
                 unit;
        }
        return "";
      },
      "");
}

CLI::Validator Positive(const std::string& unit) {
  return CLI::Validator(
      [unit](std::string& text) -> std::string {
        double v = 0;
        if (!ToNumber(text, &v) || !(v > 0)) {
          return "'" + text + "' is not a number > 0" + (unit.empty() ? "" : " ") + unit;
        }
        return "";
      },
      "");
}

CLI::Validator Finite() {
  return CLI::Validator(
      [](std::string& text) -> std::string {
        double v = 0;
        return ToNumber(text, &v) ? "" : "'" + text + "' is not a number";
      },
      "");
}

}  // namespace vtim::cli
