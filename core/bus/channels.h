// Channel names of the LaNE bus (DESIGN.md section 1) and per-channel queue capacities
// (CONVENTIONS.md: latest-wins channels 1, streams larger with seq numbers and counted drops).
#pragma once

#include <string>

namespace lane::channel {

inline constexpr const char* kTransition = "LANE_TRANSITION";
inline constexpr const char* kAck = "LANE_ACK";
inline constexpr const char* kBatchRequest = "LANE_BATCH_REQ";
inline constexpr const char* kBatch = "LANE_BATCH";
inline constexpr const char* kPolicy = "LANE_POLICY";
inline constexpr const char* kBonus = "LANE_BONUS";
inline constexpr const char* kEmbedder = "LANE_EMBEDDER";
inline constexpr const char* kEpisode = "LANE_EPISODE";
inline constexpr const char* kStats = "LANE_STATS";
inline constexpr const char* kHeartbeat = "LANE_HEARTBEAT";
inline constexpr const char* kControl = "LANE_CONTROL";
inline constexpr const char* kPriority = "LANE_PRIORITY";  // lane.priority_update_t (PER)

// Channels carried on the bulk bus (core/bus/transport.h): only their subscribers receive them.
inline bool is_bulk(const std::string& name) { return name == kBatch; }

inline constexpr int kStreamQueue = 4096;  // transitions, bonuses, batch chunks
inline constexpr int kChunkQueue = 1024;   // policy chunks (a few hundred per version)
inline constexpr int kSmallQueue = 64;     // acks, heartbeats, stats, episodes, control

}  // namespace lane::channel
