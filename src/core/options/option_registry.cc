#include "air_hloc/options/option_registry.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace air_hloc {

bool OptionRange::IsBounded() const { return std::isfinite(min) || std::isfinite(max); }

bool OptionRange::Contains(double value) const {
  if (!std::isfinite(value)) return false;
  if (min_open ? !(value > min) : !(value >= min)) return false;
  return max_open ? value < max : value <= max;
}

std::string OptionRange::Text() const {
  const std::string lo = OptionValueText(min), hi = OptionValueText(max);
  if (std::isfinite(min) && std::isfinite(max))
    return (min_open ? "(" : "[") + lo + ", " + hi + (max_open ? ")" : "]");
  if (std::isfinite(min)) return (min_open ? "> " : ">= ") + lo;
  if (std::isfinite(max)) return (max_open ? "< " : "<= ") + hi;
  return "";
}

OptionEntry& OptionEntry::Min(double value, OptionBound bound) {
  range.min = value;
  range.min_open = bound == kOpen;
  return *this;
}

OptionEntry& OptionEntry::Max(double value, OptionBound bound) {
  range.max = value;
  range.max_open = bound == kOpen;
  return *this;
}

std::string OptionEntry::CliFlag() const {
  std::string flag = "--" + name;
  std::replace(flag.begin() + 2, flag.end(), '_', '-');
  return flag;
}

OptionEntry& OptionRegistry::AddCustom(const std::string& name, const OptionValue& default_value,
                                       const std::string& help,
                                       std::function<bool(const OptionValue&, std::string*)> set,
                                       unsigned front_ends) {
  if (Find(name)) throw std::logic_error("option '" + name + "' registered twice");
  OptionEntry entry;
  entry.name = name;
  entry.default_value = default_value;
  entry.help = help;
  entry.front_ends = front_ends;
  entry.set = std::move(set);
  entries_.push_back(std::move(entry));
  return entries_.back();
}

const OptionEntry* OptionRegistry::Find(const std::string& name) const {
  for (const OptionEntry& e : entries_) {
    if (e.name == name) return &e;
  }
  return nullptr;
}

bool OptionRegistry::Set(const std::string& name, const OptionValue& value, std::string* error) {
  const OptionEntry* entry = Find(name);
  std::string message;
  OptionValue typed = value;
  if (entry && entry->IsDouble() && std::holds_alternative<int>(value))
    typed = static_cast<double>(std::get<int>(value));
  if (!entry) {
    message = "unknown option";
  } else if (entry->default_value.index() != typed.index()) {
    message = "must be " + OptionTypeName(entry->default_value) + ", got " + OptionTypeName(value);
  } else if (!InRange(*entry, typed)) {
    const OptionRange& range = entry->range;
    const bool interval = std::isfinite(range.min) && std::isfinite(range.max);
    message = (range.IsBounded() ? (interval ? "must be in " : "must be ") + range.Text()
                                 : std::string("must be finite")) +
              ", got " + OptionValueText(typed);
  } else if (entry->set(typed, &message)) {
    set_.push_back(name);
    return true;
  }
  if (error) *error = message;
  return false;
}

bool OptionRegistry::InRange(const OptionEntry& entry, const OptionValue& value) {
  if (const int* i = std::get_if<int>(&value)) return entry.range.Contains(*i);
  if (const double* d = std::get_if<double>(&value)) return entry.range.Contains(*d);
  return true;
}

bool OptionRegistry::IsSet(const std::string& name) const {
  return std::find(set_.begin(), set_.end(), name) != set_.end();
}

std::string OptionValueText(const OptionValue& value) {
  if (const bool* b = std::get_if<bool>(&value)) return *b ? "true" : "false";
  if (const int* i = std::get_if<int>(&value)) return std::to_string(*i);
  if (const double* d = std::get_if<double>(&value)) {
    char buf[32];
    std::snprintf(buf, sizeof(buf), "%g", *d);
    return buf;
  }
  return std::get<std::string>(value);
}

std::string OptionTypeName(const OptionValue& value) {
  static const char* const kNames[] = {"bool", "int", "double", "string"};
  return kNames[value.index()];
}

}  // namespace air_hloc
