// ShmSlots (core/bus/shm_slots.h): the client's segment, mapped again by name as the replay maps it;
// what the replay refuses to map; the seqlock that keeps a torn or foreign payload out.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstring>
#include <vector>

#include "core/bus/shm_slots.h"

namespace lane {
namespace {

bool name_exists(const std::string& name) {
  struct stat st {};
  return stat(("/dev/shm" + name).c_str(), &st) == 0;
}

std::vector<uint8_t> bytes_of(size_t n, uint8_t seed) {
  std::vector<uint8_t> v(n);
  for (size_t i = 0; i < n; ++i) v[i] = uint8_t(seed + 7 * i);
  return v;
}

TEST(ShmSlots, TheReplaysMappingWritesWhatTheClientReads) {
  ShmSlots client = ShmSlots::create(3, 10000);
  EXPECT_TRUE(is_shm_slots_name(client.name()));
  EXPECT_EQ(client.slots(), 3);
  EXPECT_GE(client.capacity(), 10000u);
  struct stat st {};
  ASSERT_EQ(stat(("/dev/shm" + client.name()).c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600u);

  std::string err;
  std::optional<ShmSlots> replay = ShmSlots::open(client.name(), &err);
  ASSERT_TRUE(replay) << err;
  EXPECT_EQ(replay->slots(), 3);
  EXPECT_EQ(replay->capacity(), client.capacity());
  EXPECT_FALSE(client.holds(1, 77));  // empty slots hold nothing, not even request 0
  EXPECT_FALSE(client.holds(1, 0));

  const std::vector<uint8_t> p = bytes_of(10000, 3);
  ASSERT_TRUE(replay->write(1, 77, p.size(), [&](uint8_t* d) { std::memcpy(d, p.data(), p.size()); }));
  EXPECT_TRUE(client.holds(1, 77));
  EXPECT_FALSE(client.holds(1, 78));
  EXPECT_FALSE(client.holds(0, 77));
  std::vector<uint8_t> got;
  EXPECT_TRUE(client.read(1, 77, [&](const uint8_t* d, size_t n) { got.assign(d, d + n); }));
  EXPECT_EQ(got, p);
  bool called = false;
  EXPECT_FALSE(client.read(1, 76, [&](const uint8_t*, size_t) { called = true; }));  // another request's bytes
  EXPECT_FALSE(client.read(5, 77, [&](const uint8_t*, size_t) { called = true; }));  // no such slot
  EXPECT_FALSE(called);

  // Out of range: nothing written.
  EXPECT_FALSE(replay->write(3, 1, 1, [](uint8_t*) { FAIL(); }));
  EXPECT_FALSE(replay->write(-1, 1, 1, [](uint8_t*) { FAIL(); }));
  EXPECT_FALSE(replay->write(0, 1, client.capacity() + 1, [](uint8_t*) { FAIL(); }));
  EXPECT_TRUE(replay->write(0, 1, client.capacity(), [](uint8_t*) {}));
}

// A write into the slot while the client reads it (a late write for an abandoned request into a
// slot given to the next one): the read is not whole, and its results are to be discarded.
TEST(ShmSlots, AWriteDuringTheReadMakesItTorn) {
  ShmSlots client = ShmSlots::create(1, 64);
  std::optional<ShmSlots> replay = ShmSlots::open(client.name(), nullptr);
  ASSERT_TRUE(replay);
  ASSERT_TRUE(replay->write(0, 5, 8, [](uint8_t* d) { std::memset(d, 1, 8); }));
  EXPECT_FALSE(client.read(0, 5, [&](const uint8_t*, size_t) {
    replay->write(0, 6, 8, [](uint8_t* d) { std::memset(d, 2, 8); });
  }));
  EXPECT_FALSE(client.read(0, 5, [](const uint8_t*, size_t) {}));  // request 6's now
  EXPECT_TRUE(client.read(0, 6, [](const uint8_t* d, size_t n) { EXPECT_EQ(d[n - 1], 2); }));
  // The same bytes again for the same request (a re-request served twice) are whole again.
  EXPECT_FALSE(client.read(0, 6, [&](const uint8_t*, size_t) {
    replay->write(0, 6, 8, [](uint8_t* d) { std::memset(d, 2, 8); });
  }));
  EXPECT_TRUE(client.read(0, 6, [](const uint8_t*, size_t) {}));
}

TEST(ShmSlots, TheNameGoesWithUnlinkOrTheClientAndTheMappingsStay) {
  std::string name;
  {
    ShmSlots client = ShmSlots::create(2, 100);
    name = client.name();
    EXPECT_TRUE(name_exists(name));
    std::optional<ShmSlots> replay = ShmSlots::open(name, nullptr);
    ASSERT_TRUE(replay);
    client.unlink();
    EXPECT_FALSE(client.linked());
    EXPECT_FALSE(name_exists(name));
    std::string err;
    EXPECT_FALSE(ShmSlots::open(name, &err));  // a replay restarted now cannot map it
    EXPECT_NE(err.find("No such file"), std::string::npos) << err;
    ASSERT_TRUE(replay->write(1, 9, 3, [](uint8_t* d) { d[0] = 1, d[1] = 2, d[2] = 3; }));
    EXPECT_TRUE(client.read(1, 9, [](const uint8_t* d, size_t n) {
      EXPECT_EQ(n, 3u);
      EXPECT_EQ(d[2], 3);
    }));
  }
  {
    ShmSlots client = ShmSlots::create(1, 100);
    name = client.name();
    ShmSlots moved = std::move(client);
    EXPECT_TRUE(name_exists(name));
  }
  EXPECT_FALSE(name_exists(name));  // removed by the creator's destructor
}

// What a request on the bus may name: only a segment create() makes, of this user, mode 0600,
// whose header fits its size.
TEST(ShmSlots, OpenRefusesWhatCreateDoesNotMake) {
  std::string err;
  for (const char* n : {"", "/dev/shm/lane-batch-00000000000000000000000000000000", "../etc/passwd",
                        "/lane-batch-0000000000000000000000000000000", "/lane-batch-0000000000000000000000000000000G",
                        "/lane-batch-ABCDEF00000000000000000000000000", "/lane-batch-00000000000000000000000000000000/x"}) {
    EXPECT_FALSE(ShmSlots::open(n, &err)) << n;
    EXPECT_EQ(err, "not a batch segment name") << n;
  }
  EXPECT_FALSE(ShmSlots::open("/lane-batch-0123456789abcdef0123456789abcdef", &err));
  EXPECT_NE(err.find("cannot open"), std::string::npos) << err;

  // Hand-made objects under valid names: readable by others, too short, a header that lies.
  auto make = [](const std::string& name, mode_t mode, size_t size, uint64_t slots, uint64_t slot_bytes) {
    const int fd = shm_open(name.c_str(), O_RDWR | O_CREAT | O_EXCL, 0600);
    EXPECT_GE(fd, 0);
    EXPECT_EQ(fchmod(fd, mode), 0);
    EXPECT_EQ(ftruncate(fd, off_t(size)), 0);
    const uint64_t h[3] = {0x31534c53454e414cull, slots, slot_bytes};
    EXPECT_EQ(pwrite(fd, h, sizeof h, 0), ssize_t(sizeof h));
    close(fd);
  };
  const std::string n1 = "/lane-batch-00000000000000000000000000000001";
  const std::string n2 = "/lane-batch-00000000000000000000000000000002";
  const std::string n3 = "/lane-batch-00000000000000000000000000000003";
  const std::string n4 = "/lane-batch-00000000000000000000000000000004";
  for (const auto& n : {n1, n2, n3, n4}) shm_unlink(n.c_str());
  make(n1, 0644, 3 * 4096, 2, 4096);
  EXPECT_FALSE(ShmSlots::open(n1, &err));
  EXPECT_EQ(err, "not a regular file of this user with mode 0600");
  make(n2, 0600, 4096, 1, 4096);
  EXPECT_FALSE(ShmSlots::open(n2, &err));
  EXPECT_NE(err.find("out of range"), std::string::npos) << err;
  make(n3, 0600, 3 * 4096, 3, 4096);  // 3 slots of a page do not fit in 2 pages after the header
  EXPECT_FALSE(ShmSlots::open(n3, &err));
  EXPECT_EQ(err, "header does not match the segment");
  make(n4, 0600, 3 * 4096, 2, 4096);  // the same, consistent
  std::optional<ShmSlots> ok = ShmSlots::open(n4, &err);
  ASSERT_TRUE(ok) << err;
  EXPECT_EQ(ok->slots(), 2);
  EXPECT_EQ(ok->capacity(), 4096u - 64);
  ok.reset();
  EXPECT_TRUE(name_exists(n4));  // a mapping by name never removes it: only the creator does
  for (const auto& n : {n1, n2, n3, n4}) shm_unlink(n.c_str());

  EXPECT_THROW(ShmSlots::create(0, 100), ShmError);
  EXPECT_THROW(ShmSlots::create(ShmSlots::kMaxSlots + 1, 100), ShmError);
  EXPECT_THROW(ShmSlots::create(2, ShmSlots::kMaxBytes), ShmError);
}

}  // namespace
}  // namespace lane
