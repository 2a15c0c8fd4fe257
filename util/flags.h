#pragma once

// A command's options, each bound to the variable it sets (a field of the
// command's options struct, whose initializer is the one default). From the
// bindings come the option sets Args::Parse() takes, the options' help lines
// (each with the default it reads from the variable when bound), and the
// reading: Read() sets the variables of the options given, with each
// binding's range checked as a usage error naming the option. Rules across
// fields stay in the struct's own Check(), which the command calls after.
//
// Not thread safe; a Flags lives for one command line. The variables must
// outlive it.

#include <cstdint>
#include <functional>
#include <set>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "util/args.h"

namespace dmask {

class Flags {
 public:
  // --name VALUE: an integer, or a number, in [low, high].
  Flags& Int(const std::string& name, int* value, int low, int high, const std::string& help);
  Flags& Int64(const std::string& name, int64_t* value, int64_t low, int64_t high,
               const std::string& help);
  Flags& Double(const std::string& name, double* value, double low, double high,
                const std::string& help);
  // --name VALUE (`metavar` in the help): any text.
  Flags& String(const std::string& name, std::string* value, const std::string& metavar,
                const std::string& help);
  // --name VALUE, read by `read` (a list, a pair, a file): its errors are
  // usage errors as they stand.
  Flags& Custom(const std::string& name, const std::string& metavar, const std::string& help,
                std::function<absl::Status(const std::string&)> read);
  // --name VALUE, repeatable: every value given, in order (replacing the
  // defaults when any is given).
  Flags& Repeated(const std::string& name, std::vector<std::string>* values,
                  const std::string& metavar, const std::string& help);
  // --name VALUE: comma-separated values (empty ones skipped).
  Flags& List(const std::string& name, std::vector<std::string>* values, const std::string& metavar,
              const std::string& help);
  // --name: sets *value to true.
  Flags& Switch(const std::string& name, bool* value, const std::string& help);
  // The last option's default as the help says it, instead of its value
  // (for values that mean something else: 0 threads is "all cores", an
  // empty path "off"); "" says none.
  Flags& Default(const std::string& text);
  // The last option must be given: Read() fails without it ("--name is
  // required"), before it reads any option; the help says "(required)".
  Flags& Required();
  // The last option's value as the help names it (N for integers, X for
  // numbers unless told).
  Flags& Metavar(const std::string& text);

  std::set<std::string> value_options() const;
  std::set<std::string> flag_options() const;

  // One entry per option, in binding order: "  --name METAVAR" padded to
  // the text's column, the help wrapped under it, "(default D)" at its end.
  std::string Help() const;

  // Sets the variables of the options `args` holds.
  absl::Status Read(const Args& args) const;

 private:
  struct Flag {
    std::string name, metavar, help, default_text;
    bool takes_value = true;
    bool required = false;
    std::function<absl::Status(const std::string&)> read;  // with a value
    bool* set = nullptr;                                   // a switch
    std::vector<std::string>* all = nullptr;               // a repeatable option
  };
  std::vector<Flag> flags_;
};

// A command's options bound to the fields of a `State`, whose initializers
// are the defaults.
template <typename State>
using BindFunction = void (*)(Flags* flags, State* state);

// What `bind` binds, as a command's help and its parser see it.
struct BoundOptions {
  std::string help;  // Flags::Help() with the defaults of a default `State`
  std::set<std::string> value_options, flag_options;
};
template <typename State>
BoundOptions DescribeBound(BindFunction<State> bind) {
  State defaults;
  Flags flags;
  bind(&flags, &defaults);
  return {flags.Help(), flags.value_options(), flags.flag_options()};
}

// A default `State` with the options `args` gives read into it by `bind`,
// passed to `run` (a callable taking `const Args&, State&`).
template <typename State, typename Run>
absl::Status RunBound(const Args& args, BindFunction<State> bind, const Run& run) {
  State state;
  Flags flags;
  bind(&flags, &state);
  if (absl::Status status = flags.Read(args); !status.ok()) return status;
  return run(args, state);
}

}  // namespace dmask
