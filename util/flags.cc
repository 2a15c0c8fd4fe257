#include "util/flags.h"

#include <cmath>
#include <sstream>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "util/check.h"

namespace dmask {
namespace {

constexpr size_t kTextColumn = 23;  // where the help text of every option starts
constexpr size_t kWidth = 92;       // the longest line

std::string NumberText(double value) {
  std::ostringstream text;
  text << value;
  return text.str();
}

// Reads an integer in [low, high] into *value.
template <typename Integer>
std::function<absl::Status(const std::string&)> IntegerReader(const std::string& name,
                                                              Integer* value, Integer low,
                                                              Integer high) {
  return [name, value, low, high](const std::string& text) {
    Integer parsed = 0;
    if (!absl::SimpleAtoi(text, &parsed) || parsed < low || parsed > high) {
      return UsageError(absl::StrCat("--", name, " must be an integer in ", low, "..", high,
                                     ", got '", text, "'"));
    }
    *value = parsed;
    return absl::OkStatus();
  };
}

}  // namespace

Flags& Flags::Int(const std::string& name, int* value, int low, int high, const std::string& help) {
  return Custom(name, "N", help, IntegerReader(name, value, low, high))
      .Default(absl::StrCat(*value));
}

Flags& Flags::Int64(const std::string& name, int64_t* value, int64_t low, int64_t high,
                    const std::string& help) {
  return Custom(name, "N", help, IntegerReader(name, value, low, high))
      .Default(absl::StrCat(*value));
}

Flags& Flags::Repeated(const std::string& name, std::vector<std::string>* values,
                       const std::string& metavar, const std::string& help) {
  Custom(name, metavar, help, nullptr);
  flags_.back().all = values;
  return *this;
}

Flags& Flags::List(const std::string& name, std::vector<std::string>* values,
                   const std::string& metavar, const std::string& help) {
  return Custom(name, metavar, help, [values](const std::string& text) {
    *values = absl::StrSplit(text, ',', absl::SkipEmpty());
    return absl::OkStatus();
  });
}

Flags& Flags::Double(const std::string& name, double* value, double low, double high,
                     const std::string& help) {
  return Custom(name, "X", help,
                [name, value, low, high](const std::string& text) {
                  double parsed = 0;
                  if (!absl::SimpleAtod(text, &parsed) || !std::isfinite(parsed) || parsed < low ||
                      parsed > high) {
                    return UsageError(absl::StrCat("--", name, " must be a number in ", low, "..",
                                                   high, ", got '", text, "'"));
                  }
                  *value = parsed;
                  return absl::OkStatus();
                })
      .Default(NumberText(*value));
}

Flags& Flags::String(const std::string& name, std::string* value, const std::string& metavar,
                     const std::string& help) {
  return Custom(name, metavar, help,
                [value](const std::string& text) {
                  *value = text;
                  return absl::OkStatus();
                })
      .Default(*value);
}

Flags& Flags::Custom(const std::string& name, const std::string& metavar, const std::string& help,
                     std::function<absl::Status(const std::string&)> read) {
  for (const Flag& flag : flags_) DMASK_CHECK(flag.name != name);
  Flag flag;
  flag.name = name;
  flag.metavar = metavar;
  flag.help = help;
  flag.read = std::move(read);
  flags_.push_back(std::move(flag));
  return *this;
}

Flags& Flags::Switch(const std::string& name, bool* value, const std::string& help) {
  for (const Flag& flag : flags_) DMASK_CHECK(flag.name != name);
  Flag flag;
  flag.name = name;
  flag.help = help;
  flag.takes_value = false;
  flag.set = value;
  flags_.push_back(std::move(flag));
  return *this;
}

Flags& Flags::Default(const std::string& text) {
  DMASK_CHECK(!flags_.empty());
  flags_.back().default_text = text;
  return *this;
}

Flags& Flags::Required() {
  DMASK_CHECK(!flags_.empty());
  flags_.back().required = true;
  return *this;
}

Flags& Flags::Metavar(const std::string& text) {
  DMASK_CHECK(!flags_.empty() && flags_.back().takes_value);
  flags_.back().metavar = text;
  return *this;
}

std::set<std::string> Flags::value_options() const {
  std::set<std::string> names;
  for (const Flag& flag : flags_) {
    if (flag.takes_value) names.insert(flag.name);
  }
  return names;
}

std::set<std::string> Flags::flag_options() const {
  std::set<std::string> names;
  for (const Flag& flag : flags_) {
    if (!flag.takes_value) names.insert(flag.name);
  }
  return names;
}

std::string Flags::Help() const {
  std::string help;
  for (const Flag& flag : flags_) {
    std::string line = absl::StrCat("  --", flag.name);
    if (flag.takes_value) absl::StrAppend(&line, " ", flag.metavar);
    line += line.size() + 2 <= kTextColumn ? std::string(kTextColumn - line.size(), ' ') : "  ";
    std::string text = flag.help;
    if (flag.required) absl::StrAppend(&text, " (required)");
    if (!flag.default_text.empty()) absl::StrAppend(&text, " (default ", flag.default_text, ")");
    // Wrapped at word boundaries, continuation lines under the text.
    size_t column = line.size();
    bool first = true;
    for (const absl::string_view word : absl::StrSplit(text, ' ', absl::SkipEmpty())) {
      if (!first && column + 1 + word.size() > kWidth) {
        absl::StrAppend(&line, "\n", std::string(kTextColumn, ' '));
        column = kTextColumn;
        first = true;
      }
      if (!first) {
        line += ' ';
        ++column;
      }
      absl::StrAppend(&line, word);
      column += word.size();
      first = false;
    }
    absl::StrAppend(&help, line, "\n");
  }
  return help;
}

absl::Status Flags::Read(const Args& args) const {
  for (const Flag& flag : flags_) {
    if (flag.required && !args.Has(flag.name)) {
      return UsageError(absl::StrCat("--", flag.name, " is required",
                                     flag.all != nullptr ? " (repeatable)" : ""));
    }
  }
  for (const Flag& flag : flags_) {
    if (!args.Has(flag.name)) continue;
    if (!flag.takes_value) {
      *flag.set = true;
      continue;
    }
    if (flag.all != nullptr) {
      *flag.all = args.GetAll(flag.name);
      continue;
    }
    if (absl::Status status = flag.read(args.Get(flag.name)); !status.ok()) {
      return IsUsageError(status) ? status : UsageError(status.message());
    }
  }
  return absl::OkStatus();
}

}  // namespace dmask
