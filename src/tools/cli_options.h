// The CLI11 adapter of the option registry (air_hloc/options/option_registry.h): every entry
// the CLI shows becomes a flag --name-with-dashes (plus its older spellings), and after
// parsing the flags given are stored through the registry, as the node stores the
// parameters it is given.
#pragma once

#include <CLI/CLI.hpp>
#include <deque>
#include <set>
#include <string>

#include "air_hloc/options/option_registry.h"

namespace air_hloc {

class CliOptions {
 public:
  // Adds the flags to app, except those named in `fixed` (options the tool sets itself, such
  // as the sweep's mode and k); registry must outlive this object.
  CliOptions(OptionRegistry* registry, CLI::App* app, const std::set<std::string>& fixed = {})
      : registry_(registry) {
    for (const OptionEntry& entry : registry->entries()) {
      if ((entry.front_ends & kCliOption) && !fixed.count(entry.name)) Add(entry, app);
    }
  }

  // After app's parse: stores every flag given. False with a message naming the flag.
  bool Apply(std::string* error) {
    for (const Binding& b : bindings_) {
      if (b.option->count() == 0) continue;
      std::string message;
      if (!registry_->Set(b.entry->name, b.value, &message)) {
        if (error) *error = b.entry->CliFlag() + ": " + message;
        return false;
      }
    }
    return true;
  }

 private:
  struct Binding {
    const OptionEntry* entry;
    OptionValue value;  // CLI11 writes here
    CLI::Option* option = nullptr;
  };

  void Add(const OptionEntry& entry, CLI::App* app) {
    bindings_.push_back({&entry, entry.default_value});
    Binding& b = bindings_.back();
    std::string names = entry.CliFlag();
    for (const std::string& alias : entry.cli_aliases) names += "," + alias;
    const std::string range = entry.range.Text();
    const std::string help = range.empty() ? entry.help : entry.help + " [range: " + range + "]";
    if (bool* v = std::get_if<bool>(&b.value)) {
      // CLI11 shows no default for a flag; this one says it, as --flag=false turns it off.
      b.option = app->add_flag(names, *v, help + " [default: " + (*v ? "true" : "false") + "]");
    } else if (int* i = std::get_if<int>(&b.value)) {
      b.option = app->add_option(names, *i, help);
    } else if (double* d = std::get_if<double>(&b.value)) {
      b.option = app->add_option(names, *d, help);
    } else {
      b.option = app->add_option(names, std::get<std::string>(b.value), help);
    }
    b.option->capture_default_str();
  }

  OptionRegistry* registry_;
  std::deque<Binding> bindings_;  // stable addresses for CLI11's references
};

}  // namespace air_hloc
