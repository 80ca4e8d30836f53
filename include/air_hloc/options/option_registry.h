// One table of the options every front end offers (the CLI tools' flags, the node's ROS
// parameters): a canonical snake_case name, the type, the default, the help text and which
// front ends show it. The thin adapters (options/cli_options.h, ros/node_options.cc) only
// turn their own syntax into Set() calls, so that a name, a default or a help text exists
// once. Defaults are not written here: each entry is bound to a field and takes that
// field's value at registration, so a registry built on default-constructed structs shows
// the structs' defaults. A numeric entry's range is the one its struct's Check() enforces
// (option_registry_test keeps the two in step): Set() refuses a value outside it with a
// message that gives the range, and --help and the docs show it.
#pragma once

#include <functional>
#include <limits>
#include <string>
#include <variant>
#include <vector>

namespace air_hloc {

// A value as the front ends deliver it; the index is the option's type.
using OptionValue = std::variant<bool, int, double, std::string>;

// Which front ends offer an option (a bit set).
enum OptionFrontEnd : unsigned {
  kCliOption = 1u << 0,
  kNodeOption = 1u << 1,
  kEveryFrontEnd = kCliOption | kNodeOption,
};

// The valid values of a numeric option. Infinities and NaN are never in it.
struct OptionRange {
  double min = -std::numeric_limits<double>::infinity();
  double max = std::numeric_limits<double>::infinity();
  bool min_open = false;  // min itself is outside
  bool max_open = false;

  bool IsBounded() const;
  bool Contains(double value) const;
  // "[0, 1]", "(0, 1]", ">= 1", "> 0", "<= 1"; "" when unbounded.
  std::string Text() const;
};

// For OptionEntry::Min / Max: whether the bound itself is outside the range.
enum OptionBound : bool { kClosed = false, kOpen = true };

struct OptionEntry {
  // The ROS parameter name; the CLI flag is "--" + name with '_' replaced by '-'.
  std::string name;
  OptionValue default_value;
  std::string help;
  unsigned front_ends = kEveryFrontEnd;
  // Further CLI spellings kept for scripts, with their dashes ("--threads"); for a bool, a
  // leading '!' makes a flag that sets false ("!--no-guided").
  std::vector<std::string> cli_aliases;
  // Stores a value of the entry's type; false with a message (without the name) for a value
  // the field cannot take (an unknown enum name).
  std::function<bool(const OptionValue&, std::string*)> set;
  OptionRange range;  // int and double entries only

  // Chainable, at registration: r->Add("ratio", ...).Min(0, kOpen).Max(1).
  OptionEntry& Min(double value, OptionBound bound = kClosed);
  OptionEntry& Max(double value, OptionBound bound = kClosed);

  bool IsBool() const { return std::holds_alternative<bool>(default_value); }
  bool IsInt() const { return std::holds_alternative<int>(default_value); }
  bool IsDouble() const { return std::holds_alternative<double>(default_value); }
  bool IsString() const { return std::holds_alternative<std::string>(default_value); }
  // "--" + the name with dashes.
  std::string CliFlag() const;
};

class OptionRegistry {
 public:
  // Binds an option to *field (bool, int, double or std::string), which must outlive the
  // registry; the default is the field's current value. Returns the entry for aliases.
  template <typename T>
  OptionEntry& Add(const std::string& name, T* field, const std::string& help,
                   unsigned front_ends = kEveryFrontEnd) {
    return AddCustom(
        name, OptionValue(*field), help,
        [field](const OptionValue& value, std::string*) {
          *field = std::get<T>(value);
          return true;
        },
        front_ends);
  }
  // An option stored through `set` (an enum by name, a pair of fields).
  OptionEntry& AddCustom(const std::string& name, const OptionValue& default_value,
                         const std::string& help,
                         std::function<bool(const OptionValue&, std::string*)> set,
                         unsigned front_ends = kEveryFrontEnd);

  // In registration order.
  const std::vector<OptionEntry>& entries() const { return entries_; }
  // nullptr for an unknown name.
  const OptionEntry* Find(const std::string& name) const;

  // Stores a value (an int is accepted where a double goes) and remembers that the option
  // was given. False with a message (not naming the option: each front end names it in its
  // own syntax) for an unknown name, a wrong type, a number outside the range or a value the
  // option refuses.
  bool Set(const std::string& name, const OptionValue& value, std::string* error);
  // Whether Set() stored a value for the option.
  bool IsSet(const std::string& name) const;

 private:
  static bool InRange(const OptionEntry& entry, const OptionValue& value);

  std::vector<OptionEntry> entries_;
  std::vector<std::string> set_;
};

// "true", "0.85", "10", a string as it is (empty: "").
std::string OptionValueText(const OptionValue& value);
// "bool", "int", "double", "string".
std::string OptionTypeName(const OptionValue& value);

}  // namespace air_hloc
