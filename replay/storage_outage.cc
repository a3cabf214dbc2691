#include "replay/storage_outage.h"

#include <sys/statvfs.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <thread>

#include "core/clock.h"
#include "core/bus/heartbeat.h"
#include "core/store/sqlite.h"

namespace lane::replay {

std::string storage_problem(const std::string& db_path, int64_t min_free_bytes) {
  const size_t slash = db_path.find_last_of('/');
  const std::string dir = slash == std::string::npos ? "." : db_path.substr(0, slash + 1);
  if (::access(dir.c_str(), W_OK) != 0) return "directory " + dir + ": " + std::strerror(errno);
  if (::access(db_path.c_str(), F_OK) == 0 && ::access(db_path.c_str(), W_OK) != 0)
    return db_path + ": " + std::strerror(errno);
  struct statvfs vs {};
  if (::statvfs(dir.c_str(), &vs) == 0) {
    const int64_t free_bytes = int64_t(vs.f_bavail) * int64_t(vs.f_frsize);
    if (free_bytes < min_free_bytes)
      return std::to_string(free_bytes >> 20) + " MB free, " + std::to_string(min_free_bytes >> 20) + " MB wanted";
  }
  try {
    Db db(db_path);
    Transaction tx(db);
    db.exec("CREATE TABLE IF NOT EXISTS replay_meta(key TEXT PRIMARY KEY, value INTEGER NOT NULL)");
    db.exec("INSERT OR REPLACE INTO replay_meta(key, value) VALUES('storage_probe_utime', " +
            std::to_string(now_us()) + ")");
    tx.commit();
  } catch (const StorageError& e) {
    return e.what();
  }
  return "";
}

bool wait_for_storage(Node& node, const ReplayOptions& o, const std::string& why, const std::function<bool()>& stop) {
  Heartbeat hb(node, "replay");
  hb.set_state("storage_unavailable");
  hb.set_detail(why.substr(0, 200));
  double next_try = mono_s() + o.retry_s;
  while (!stop()) {
    node.spin_once(100);  // nothing is subscribed: keeps the transport drained
    hb.tick();
    if (mono_s() < next_try) continue;
    const std::string p = storage_problem(o.db_path, o.min_free_mb << 20);
    if (p.empty()) return true;
    hb.set_detail(p.substr(0, 200));
    next_try = mono_s() + o.retry_s;
  }
  return false;
}

}  // namespace lane::replay
