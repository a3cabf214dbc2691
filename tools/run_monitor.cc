#include "tools/run_monitor.h"

#include <spdlog/spdlog.h>

#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "core/bus/channels.h"
#include "core/clock.h"
#include "core/bus/heartbeat.h"
#include "core/store/record_db.h"

namespace lane {

namespace {

// The file's text; false when it cannot be read.
bool read_text(const std::filesystem::path& p, std::string* out) {
  std::FILE* f = std::fopen(p.c_str(), "rb");
  if (!f) return false;
  char buf[4096];
  size_t n;
  out->clear();
  while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) out->append(buf, n);
  std::fclose(f);
  return true;
}

// Lines of `text` indented by four spaces: a markdown code block, shown verbatim.
std::string code_block(const std::string& text) {
  std::string o;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) o += "    " + line + "\n";
  return o;
}

}  // namespace

std::string run_config_markdown(const std::string& run_dir) {
  const std::filesystem::path dir(run_dir.empty() ? "." : run_dir);
  std::string config, overrides;
  if (!read_text(dir / "config.yaml", &config)) return "";
  std::string md = "config.yaml:\n\n" + code_block(config);
  if (read_text(dir / "overrides.txt", &overrides) && !overrides.empty())
    md += "\noverrides.txt (each line a --set after config.yaml, in order):\n\n" + code_block(overrides);
  return md;
}

RunMonitor::RunMonitor(Node& node, const std::string& db_path, int eval_window, int best_min_episodes)
    : node_(node), eval_window_(eval_window), best_min_episodes_(best_min_episodes) {
  if (!db_path.empty()) {
    db_ = std::make_unique<Db>(db_path);
    db_->exec(
        "CREATE TABLE IF NOT EXISTS episodes(actor_id INTEGER NOT NULL, episode_id INTEGER NOT NULL,"
        " task TEXT NOT NULL, episode_return REAL NOT NULL, length INTEGER NOT NULL, success INTEGER NOT NULL,"
        " eval INTEGER NOT NULL, policy_version INTEGER NOT NULL, actor_env_steps INTEGER NOT NULL,"
        " run_env_steps INTEGER NOT NULL, utime INTEGER NOT NULL, PRIMARY KEY(actor_id, episode_id))");
    db_->exec(
        "CREATE TABLE IF NOT EXISTS metrics(utime INTEGER NOT NULL, source TEXT NOT NULL, name TEXT NOT NULL,"
        " value REAL NOT NULL)");
    db_->exec("CREATE INDEX IF NOT EXISTS metrics_name ON metrics(name, utime)");
    db_->exec(
        "CREATE TABLE IF NOT EXISTS heartbeats(sender TEXT PRIMARY KEY, role TEXT NOT NULL, first_utime INTEGER NOT NULL,"
        " last_utime INTEGER NOT NULL, count INTEGER NOT NULL, last_state TEXT NOT NULL, last_detail TEXT NOT NULL)");
    db_->exec("CREATE TABLE IF NOT EXISTS run_events(utime INTEGER, event TEXT, detail TEXT)");
    check_schema_version(*db_, "monitor", 1);
    load_history();
    best_ = load_best_policy(*db_);
    Stmt a = db_->prepare("INSERT INTO run_events(utime, event, detail) VALUES(?, 'alive', 'lane-monitor')");
    a.bind(1, now_us()).run();
    alive_rowid_ = db_->last_insert_id();
    alive_s_ = mono_s();
    const std::filesystem::path dir = std::filesystem::path(db_path).parent_path() / "tb";
    try {
      tb_ = std::make_unique<TbEventWriter>(dir.string());
    } catch (const TbError& e) {
      spdlog::warn("no TensorBoard events: {}", e.what());
    }
    poll_db();
    tb_config(std::filesystem::path(db_path).parent_path().string());
  }
  node_.subscribe<episode_t>(channel::kEpisode, [this](const episode_t& e) { on_episode(e); }, channel::kSmallQueue);
  node_.subscribe<stats_t>(channel::kStats, [this](const stats_t& s) { on_stats(s); }, channel::kSmallQueue);
  node_.subscribe<heartbeat_t>(channel::kHeartbeat, [this](const heartbeat_t& h) { on_heartbeat(h); },
                               channel::kSmallQueue);
  node_.subscribe<embedder_status_t>(channel::kEmbedder, [this](const embedder_status_t& e) { on_embedder(e); },
                                     channel::kSmallQueue);
}

RunMonitor::~RunMonitor() {
  for (const auto& r : rounds_.flush()) tb_round(r);
  if (!tb_) return;
  try {
    tb_->flush();
  } catch (const TbError& e) {
    spdlog::warn("TensorBoard events stopped: {}", e.what());
  }
}

void RunMonitor::load_history() {
  Stmt n = db_->prepare("SELECT COUNT(*), COALESCE(MAX(policy_version), -1) FROM episodes WHERE eval=1");
  if (n.step()) {
    eval_count_ = static_cast<int>(n.col_int(0));
    policy_version_ = n.col_int(1);
  }
  Stmt w = db_->prepare("SELECT success FROM (SELECT success, utime FROM episodes WHERE eval=1"
                        " ORDER BY utime DESC LIMIT ?) ORDER BY utime");
  w.bind(1, int64_t(eval_window_));
  while (w.step()) eval_recent_.push_back(w.col_int(0) != 0);
}

void RunMonitor::poll_db() {
  if (!db_) return;
  const double now = mono_s();
  if (db_->has_table("replay_meta")) {
    Stmt q = db_->prepare("SELECT value FROM replay_meta WHERE key='online_ingested'");
    int64_t v = q.step() ? q.col_int(0) : 0;
    if (v != stored_steps_) stored_changed_s_ = now;
    stored_steps_ = v;
  }
  for (auto& [ch, n] : node_.rejected_by_channel()) record_rejects("monitor", "rejected_" + ch, double(n), now_us());
  for (auto& [ch, n] : invalid_) record_rejects("monitor", "invalid_" + ch, double(n), now_us());
  if (now - alive_s_ >= 5.0) {
    Stmt a = db_->prepare("UPDATE run_events SET utime=? WHERE rowid=?");
    a.bind(1, now_us()).bind(2, alive_rowid_).run();
    alive_s_ = now;
  }
  if (!tb_) return;
  if (tb_rate_steps_ < 0 || now - tb_rate_s_ >= 10.0) {
    if (tb_rate_steps_ >= 0 && env_steps() > tb_rate_steps_)
      tb_scalar("system/env_steps_per_s", (env_steps() - tb_rate_steps_) / (now - tb_rate_s_));
    tb_rate_steps_ = env_steps();
    tb_rate_s_ = now;
  }
  if (now - tb_flush_s_ >= 1.0) {
    try {
      tb_->flush();
    } catch (const TbError& e) {
      spdlog::warn("TensorBoard events stopped: {}", e.what());
      tb_.reset();
    }
    tb_flush_s_ = now;
  }
}

void RunMonitor::tb_scalar(const std::string& tag, double v) {
  if (!tb_ || tag.size() > 128) return;
  for (char c : tag)  // names from the bus become tags only if they look like names
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '_' && c != '/' && c != '.' && c != '-') return;
  try {
    tb_->add_scalar(tag, v, record_steps());
  } catch (const TbError& e) {  // disk full: the run goes on without them
    spdlog::warn("TensorBoard events stopped: {}", e.what());
    tb_.reset();
  }
}

void RunMonitor::tb_config(const std::string& run_dir) {
  if (!tb_) return;
  const std::string text = run_config_markdown(run_dir);
  if (text.empty()) return;
  const std::filesystem::path tb_dir = std::filesystem::path(tb_->path()).parent_path();
  std::vector<std::string> files;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(tb_dir, ec))
    if (e.path().filename().string().rfind("events.out.tfevents.", 0) == 0 && e.path() != tb_->path())
      files.push_back(e.path().string());
  std::optional<TbText> last;  // the newest run/config of the earlier files
  for (const std::string& f : files) {
    try {
      for (TbText& t : read_tb_texts(f, /*damaged_tail_ok=*/true))
        if (t.tag == "run/config" && (!last || t.wall_time >= last->wall_time)) last = std::move(t);
    } catch (const TbError& e) {  // unreadable: counted as holding none
      spdlog::warn("{}", e.what());
    }
  }
  if (last && last->text == text) return;
  try {
    tb_->add_text("run/config", text, last ? record_steps() : 0);
  } catch (const TbError& e) {
    spdlog::warn("TensorBoard events stopped: {}", e.what());
    tb_.reset();
  }
}

void RunMonitor::tb_round(const EvalRounds::Round& r) {
  if (!tb_) return;
  try {
    tb_->add_scalar("eval/success_rate", r.success_rate, r.step);
    tb_->add_scalar("eval/return_mean", r.return_mean, r.step);
  } catch (const TbError& e) {
    spdlog::warn("TensorBoard events stopped: {}", e.what());
    tb_.reset();
  }
}

// The best policy: highest mean evaluation success over a version's evaluation episodes (at
// least best_min_episodes of them), ties to the newer version, among the stored versions.
void RunMonitor::update_best() {
  if (!db_->has_table("policies")) return;
  Stmt q = db_->prepare(
      "SELECT policy_version, AVG(success), COUNT(*) FROM episodes WHERE eval=1 AND policy_version >= 0"
      " AND policy_version IN (SELECT policy_version FROM policies)"
      " GROUP BY policy_version HAVING COUNT(*) >= ? ORDER BY AVG(success) DESC, policy_version DESC LIMIT 1");
  q.bind(1, int64_t(best_min_episodes_));
  if (!q.step()) return;
  BestPolicy b{q.col_int(0), q.col_double(1), q.col_int(2)};
  q.reset();  // its read snapshot closed before the write (see Transaction)
  if (best_ && best_->policy_version == b.policy_version && best_->episodes == b.episodes) return;
  if (mark_best_policy(*db_, b)) best_ = b;
}

void RunMonitor::on_episode(const episode_t& e) {
  if (!std::isfinite(e.episode_return) || e.env_steps < 0 || e.length < 0) {
    ++invalid_[channel::kEpisode];  // not recordable (SQLite stores NaN as NULL)
    return;
  }
  int64_t& steps = actor_steps_[e.header.sender];
  steps = std::max(steps, e.env_steps);
  if (e.policy_version > policy_version_) policy_version_ = e.policy_version;
  for (const auto& r : rounds_.add(e.actor_id, e.env_steps, e.eval, e.success, e.episode_return, record_steps()))
    tb_round(r);
  if (e.eval) {
    eval_recent_.push_back(e.success);
    if (static_cast<int>(eval_recent_.size()) > eval_window_) eval_recent_.erase(eval_recent_.begin());
    ++eval_count_;
    tb_scalar("eval/success", eval_success());  // over the latest eval_window episodes
    tb_scalar("eval/episode_return", e.episode_return);
  } else {
    tb_scalar("train/success", e.success ? 1.0 : 0.0);
    tb_scalar("train/episode_return", e.episode_return);
    tb_scalar("train/episode_length", e.length);
  }
  if (!db_) return;
  Stmt s = db_->prepare(
      "INSERT OR IGNORE INTO episodes(actor_id, episode_id, task, episode_return, length, success, eval,"
      " policy_version, actor_env_steps, run_env_steps, utime) VALUES(?,?,?,?,?,?,?,?,?,?,?)");
  s.bind(1, e.actor_id).bind(2, e.episode_id).bind(3, e.task).bind(4, double(e.episode_return));
  s.bind(5, e.length).bind(6, int(e.success)).bind(7, int(e.eval)).bind(8, e.policy_version);
  s.bind(9, e.env_steps).bind(10, record_steps()).bind(11, e.header.utime);
  s.run();
  if (e.eval) update_best();
}

void RunMonitor::record_rejects(const std::string& sender, const std::string& name, double v, int64_t utime) {
  if (!std::isfinite(v)) return;
  double& last = rejects_[sender + "/" + name];
  if (v == last || !db_) return;
  last = v;
  Stmt s = db_->prepare("INSERT INTO metrics(utime, source, name, value) VALUES(?,?,?,?)");
  s.bind(1, utime).bind(2, sender).bind(3, name).bind(4, v);
  s.run();
}

void RunMonitor::on_stats(const stats_t& s) {
  for (int i = 0; i < s.n && i < int(s.names.size()) && i < int(s.values.size()); ++i) {
    const std::string& k = s.names[i];
    double v = s.values[i];
    if (s.role == "learner" && k.rfind("rejected_", 0) != 0) tb_scalar("learner/" + k, v);
    if (k.rfind("rejected_", 0) == 0) record_rejects(s.header.sender, k, v, s.header.utime);
    int64_t count = 0;
    if (k.rfind("rejected_", 0) != 0 && !stat_count(v, &count)) continue;  // NaN, negative, huge
    if (s.role == "actor" && k == "env_steps") {
      int64_t& steps = actor_steps_[s.header.sender];
      steps = std::max(steps, count);
    } else if (s.role == "actor" && k == "policy_version") {
      policy_version_ = std::max(policy_version_, count);
    } else if (s.role == "learner" && k == "updates_per_s") {
      updates_per_s_ = v;
    } else if (s.role == "learner" && k == "updates") {
      updates_ = count;
    }
  }
}

void RunMonitor::on_heartbeat(const heartbeat_t& h) {
  beats_[h.header.sender] = Beat{h, mono_s()};
  if (!db_) return;
  Stmt s = db_->prepare(
      "INSERT INTO heartbeats(sender, role, first_utime, last_utime, count, last_state, last_detail)"
      " VALUES(?1, ?2, ?3, ?3, 1, ?4, ?5) ON CONFLICT(sender) DO UPDATE SET last_utime=?3, count=count+1,"
      " last_state=?4, last_detail=?5");
  s.bind(1, h.header.sender).bind(2, h.role).bind(3, h.header.utime).bind(4, h.state).bind(5, h.detail);
  s.run();
}

void RunMonitor::on_embedder(const embedder_status_t& e) {
  for (double v : {double(e.epsilon), double(e.recon_loss), double(e.near_fraction), double(e.latent_spread)})
    if (!std::isfinite(v)) {
      ++invalid_[channel::kEmbedder];
      return;
    }
  const std::pair<int64_t, int64_t> round{e.model_version, e.rejected_models};
  // A re-send of a status already recorded, or one before any round (the pace, re-sent).
  if (round == embedder_round_ || e.model_version + e.rejected_models == 0) return;
  embedder_round_ = round;
  epsilon_ = e.epsilon;
  tb_scalar("embedder/epsilon", e.epsilon);
  tb_scalar("embedder/recon_loss", e.recon_loss);
  tb_scalar("embedder/near_fraction", e.near_fraction);
  tb_scalar("embedder/latent_spread", e.latent_spread);
  if (!db_) return;
  Stmt s = db_->prepare("INSERT INTO metrics(utime, source, name, value) VALUES(?,?,?,?)");
  for (auto [name, v] : {std::pair<const char*, double>{"embedder_epsilon", e.epsilon},
                         {"embedder_recon_loss", e.recon_loss},
                         {"embedder_near_fraction", e.near_fraction},
                         {"embedder_latent_spread", e.latent_spread},
                         {"embedder_rejected_models", double(e.rejected_models)},
                         {"embedder_model_version", double(e.model_version)}}) {
    s.bind(1, e.header.utime).bind(2, e.header.sender).bind(3, std::string(name)).bind(4, v);
    s.run();
  }
}

int64_t RunMonitor::actor_reported_steps() const {
  int64_t n = 0;
  for (auto& [k, v] : actor_steps_) n += v;
  return n;
}

int64_t RunMonitor::env_steps() const { return stored_steps_ >= 0 ? stored_steps_ : actor_reported_steps(); }

bool RunMonitor::budget_spent(int64_t budget, double stall_s) const {
  if (budget <= 0) return false;
  if (env_steps() >= budget) return true;
  return stored_steps_ >= 0 && actor_reported_steps() >= budget && mono_s() - stored_changed_s_ >= stall_s;
}
double RunMonitor::updates_per_s() const { return updates_per_s_; }
int64_t RunMonitor::learner_updates() const { return updates_; }

double RunMonitor::eval_success() const {
  if (eval_recent_.empty()) return -1;
  int k = 0;
  for (bool b : eval_recent_) k += b;
  return double(k) / eval_recent_.size();
}

int RunMonitor::live_roles(const std::string& role, double within_s) const {
  int n = 0;
  double now = mono_s();
  for (auto& [k, b] : beats_)
    if (b.hb.role == role && now - b.seen_s <= within_s) ++n;
  return n;
}

bool RunMonitor::actors_holding() const {
  int n = 0;
  double now = mono_s();
  for (auto& [k, b] : beats_) {
    if (b.hb.role != "actor" || now - b.seen_s > 3.0) continue;
    if (b.hb.state != "done") return false;
    ++n;
  }
  return n > 0;
}

std::string RunMonitor::progress_line(int64_t budget) const {
  char buf[256];
  double ev = eval_success();
  std::string eval = ev < 0 ? "-" : std::to_string(int(ev * 100 + 0.5)) + "%";
  std::snprintf(buf, sizeof buf, "steps %lld%s | updates %lld (%.1f/s) | eval %s | epsilon %s | policy v%lld | actors %d",
                static_cast<long long>(env_steps()),
                budget > 0 ? ("/" + std::to_string(budget)).c_str() : "", static_cast<long long>(updates_),
                updates_per_s_, eval.c_str(), epsilon_ < 0 ? "-" : std::to_string(epsilon_).substr(0, 5).c_str(),
                static_cast<long long>(policy_version_), live_roles("actor", 3.0));
  return buf;
}

std::string RunMonitor::status_table() const {
  std::ostringstream o;
  char buf[512];
  std::snprintf(buf, sizeof buf, "%-14s %-9s %-9s %8s %9s  %s\n", "sender", "role", "state", "pid", "uptime_s", "detail");
  o << buf;
  double now = mono_s();
  for (auto& [k, b] : beats_) {
    std::snprintf(buf, sizeof buf, "%-14s %-9s %-9s %8d %9.1f  %s%s\n", k.c_str(), b.hb.role.c_str(),
                  b.hb.state.c_str(), b.hb.pid, b.hb.uptime_s, b.hb.detail.c_str(),
                  now - b.seen_s > 3 ? "  (silent)" : "");
    o << buf;
  }
  return o.str();
}

}  // namespace lane
