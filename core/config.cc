#include "core/config.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>
#include <type_traits>

namespace lane {

const std::vector<std::string>& known_config_sections() {
  static const std::vector<std::string> s = {"run",     "lcm",     "env",      "actor",   "planner",
                                             "replay",  "learner", "tdmpc",    "embedder", "security"};
  return s;
}

namespace {

std::string section_of(const std::string& key) { return key.substr(0, key.find('.')); }

template <class T>
T parse_scalar(const std::string& key, const std::string& text, const char* what) {
  try {
    YAML::Node n = YAML::Load(text);
    if (!n.IsScalar()) throw YAML::Exception(YAML::Mark::null_mark(), "not a scalar");
    return n.as<T>();
  } catch (const YAML::Exception&) {
    throw ConfigError(key + ": expected " + what + ", got '" + text + "'");
  }
}

std::string fmt_num(double x) {
  std::ostringstream s;
  s << x;
  return s.str();
}

}  // namespace

void Config::add_entry(const std::string& key, Entry e) {
  if (key.find('.') == std::string::npos)
    throw std::logic_error("config key without section: " + key);
  if (!borrowing_) owned_sections_.insert(section_of(key));
  entries_[key] = std::move(e);
}

template <class B>
static std::string fmt_bound(B b) {
  if constexpr (std::is_integral_v<B>) return std::to_string(b);
  else return fmt_num(b);
}

// Integer or floating entry: parse as Parsed, check [lo, hi], store as V.
template <class V, class Parsed, class Bound>
static std::function<void(const std::string&, const std::string&)> numeric_assign(const std::string& key, V* v,
                                                                                  Bound lo, Bound hi,
                                                                                  const char* what) {
  return [=](const std::string& t, const std::string&) {
    auto x = parse_scalar<Parsed>(key, t, what);
    bool finite = true;
    if constexpr (std::is_floating_point_v<Parsed>) finite = std::isfinite(x);
    if (!finite || x < lo || x > hi)
      throw ConfigError(key + " = " + t + " is out of range [" + fmt_bound(lo) + ", " + fmt_bound(hi) + "]");
    *v = static_cast<V>(x);
  };
}

void Config::add(const std::string& key, int64_t* v, int64_t lo, int64_t hi, const std::string& help) {
  add_entry(key, Entry{help, numeric_assign<int64_t, int64_t>(key, v, lo, hi, "an integer"),
                       [=] { return std::to_string(*v); }});
}

void Config::add(const std::string& key, int* v, int64_t lo, int64_t hi, const std::string& help) {
  add_entry(key, Entry{help, numeric_assign<int, int64_t>(key, v, lo, hi, "an integer"),
                       [=] { return std::to_string(*v); }});
}

void Config::add(const std::string& key, double* v, double lo, double hi, const std::string& help) {
  add_entry(key, Entry{help, numeric_assign<double, double>(key, v, lo, hi, "a number"), [=] { return fmt_num(*v); }});
}

void Config::add(const std::string& key, float* v, double lo, double hi, const std::string& help) {
  add_entry(key, Entry{help, numeric_assign<float, double>(key, v, lo, hi, "a number"), [=] { return fmt_num(*v); }});
}

void Config::add(const std::string& key, bool* v, const std::string& help) {
  add_entry(key, Entry{help,
                       [=](const std::string& t, const std::string& origin) {
                         *v = parse_scalar<bool>(key, t, "true or false");
                       },
                       [=] { return std::string(*v ? "true" : "false"); }});
}

void Config::add(const std::string& key, std::string* v, const std::string& help,
                 std::vector<std::string> choices) {
  add_entry(key, Entry{help,
                       [=](const std::string& t, const std::string& origin) {
                         auto x = parse_scalar<std::string>(key, t, "a string");
                         if (!choices.empty() && std::find(choices.begin(), choices.end(), x) == choices.end()) {
                           std::string all;
                           for (auto& c : choices) all += (all.empty() ? "" : ", ") + c;
                           throw ConfigError(key + " = '" + x + "' is not one of: " + all);
                         }
                         *v = x;
                       },
                       [=] { return YAML::Dump(YAML::Node(*v)); }});
}

void Config::assign(const std::string& key, const std::string& value, const std::string& origin) {
  auto it = entries_.find(key);
  if (it == entries_.end()) {
    const auto& known = known_config_sections();
    std::string sec = section_of(key);
    bool mine = owned_sections_.count(sec) > 0;
    if (!mine && key.find('.') != std::string::npos &&
        std::find(known.begin(), known.end(), sec) != known.end())
      return;  // another service's section
    throw ConfigError("unknown key '" + key + "' (" + origin + ")");
  }
  it->second.assign(value, origin);
}

void Config::load_file(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw ConfigError("config file '" + path + "' cannot be read");
  std::stringstream ss;
  ss << f.rdbuf();
  load_string(ss.str(), path);
}

void Config::load_string(const std::string& yaml, const std::string& origin) {
  YAML::Node root;
  try {
    root = YAML::Load(yaml);
  } catch (const YAML::Exception& e) {
    throw ConfigError(origin + ": not valid YAML (line " + std::to_string(e.mark.line + 1) + ")");
  }
  if (root.IsNull()) return;
  if (!root.IsMap()) throw ConfigError(origin + ": top level must be a map of sections");
  for (auto sec : root) {
    std::string s = sec.first.as<std::string>();
    if (!sec.second.IsMap()) {
      if (sec.second.IsNull()) continue;
      throw ConfigError(origin + ": section '" + s + "' must be a map");
    }
    for (auto kv : sec.second) {
      std::string key = s + "." + kv.first.as<std::string>();
      if (!kv.second.IsScalar()) {
        if (entries_.count(key)) throw ConfigError(key + ": expected a single value (" + origin + ")");
        assign(key, "", origin);  // unknown-key check
        continue;
      }
      assign(key, kv.second.Scalar(), origin);
    }
  }
}

void Config::set(const std::string& assignment) {
  auto eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0)
    throw ConfigError("--set '" + assignment + "': expected section.key=value");
  std::string key = assignment.substr(0, eq);
  if (key.find('.') == std::string::npos) throw ConfigError("unknown key '" + key + "' (--set)");
  assign(key, assignment.substr(eq + 1), "--set");
}

std::string Config::dump() const {
  std::ostringstream out;
  std::string cur;
  for (auto& [k, e] : entries_) {
    std::string sec = section_of(k);
    if (sec != cur) {
      out << sec << ":\n";
      cur = sec;
    }
    out << "  " << k.substr(sec.size() + 1) << ": " << e.show() << "\n";
  }
  return out.str();
}

std::string Config::help() const {
  std::ostringstream out;
  for (auto& [k, e] : entries_) out << k << ": " << e.show() << "  # " << e.help << "\n";
  return out.str();
}

}  // namespace lane
