# lane_bus: everything that puts bytes on LCM or shared memory and takes them off: the transport
# (udpm, tcpq, in-memory), the typed Node and its envelope (MAC, replay check), the bus key,
# chunked transfers, the actor outbox, heartbeats and control, replay batches (codec, client,
# shared-memory slots) and the chunked policy transfer. -> core/ (base).
lane_add_library(lane_bus
  SOURCES transport.cc chunking.cc mac.cc envelope.cc node.cc bus_security.cc heartbeat.cc batch_codec.cc
          batch_client.cc shm_slots.cc outbox.cc control.cc policy_transfer.cc
  DEPS lane_core lane_lcmtypes lcm::lcm PkgConfig::SODIUM Threads::Threads)
