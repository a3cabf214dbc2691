// YAML configuration with a declared schema: every key is registered with its type, default
// (the variable's current value), range and help; files and `--set key=value` overrides are
// checked against it. Keys are `section.name`. A run's config file holds the sections of every
// service; a binary checks the sections it owns (registered keys in, not borrowed) and skips the
// other known sections.
// Errors throw ConfigError with one line naming the key and the problem. Not thread-safe.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

namespace lane {

// How the program was started is wrong in a way that is not a config key (a missing or exposed
// key file, say): run_cli prints its one line and exits 2.
struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct ConfigError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// The sections any LaNE config file may hold.
const std::vector<std::string>& known_config_sections();

class Config {
 public:
  void add(const std::string& key, int* v, int64_t lo, int64_t hi, const std::string& help);
  void add(const std::string& key, int64_t* v, int64_t lo, int64_t hi, const std::string& help);
  void add(const std::string& key, double* v, double lo, double hi, const std::string& help);
  void add(const std::string& key, float* v, double lo, double hi, const std::string& help);
  void add(const std::string& key, bool* v, const std::string& help);
  // choices empty = any string
  void add(const std::string& key, std::string* v, const std::string& help,
           std::vector<std::string> choices = {});

  // Keys added while borrowing (e.g. the actor reading learner.utd) do not make this binary the
  // checker of their section: unknown keys there are left to the section's owner.
  void set_borrowing(bool b) { borrowing_ = b; }

  void load_file(const std::string& path);
  void load_string(const std::string& yaml, const std::string& origin = "<string>");
  // "section.key=value"; value parsed as YAML scalar.
  void set(const std::string& assignment);
  void set_all(const std::vector<std::string>& assignments) {
    for (auto& a : assignments) set(a);
  }
  bool has(const std::string& key) const { return entries_.count(key) > 0; }
  // Current values as YAML, section by section (what the run used).
  std::string dump() const;
  // One line per key: "section.key: value  # help" (--print-config).
  std::string help() const;

 private:
  struct Entry {
    std::string help;
    std::function<void(const std::string& text, const std::string& origin)> assign;
    std::function<std::string()> show;
  };
  void add_entry(const std::string& key, Entry e);
  void assign(const std::string& key, const std::string& value, const std::string& origin);
  std::map<std::string, Entry> entries_;
  std::set<std::string> owned_sections_;
  bool borrowing_ = false;
};

}  // namespace lane
