#include <gtest/gtest.h>

#include <asio.hpp>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <cmath>
#include <limits>
#include <thread>

#include "duet/drivers/mocap.h"

namespace duet {
namespace {

std::vector<MocapObject> Objects(int n) {
  std::vector<MocapObject> v;
  for (int i = 0; i < n; ++i) {
    MocapObject o;
    o.name = "A_Seg" + std::to_string(i);
    o.translation_mm[0] = i * 10.5;
    o.translation_mm[2] = 1000;
    o.rotation_rad[1] = 0.25 * i;
    v.push_back(o);
  }
  return v;
}

TEST(ViconTest, GoldenDatagramBytes) {
  MocapObject o;
  o.name = "Hips";
  o.translation_mm[0] = 1.0;
  o.rotation_rad[2] = -0.5;
  auto d = EncodeViconObjectStream(0x01020304, {o}).value();
  ASSERT_EQ(d.size(), 1u);
  const std::string& b = d[0];
  ASSERT_EQ(b.size(), 80u);
  EXPECT_EQ(b.substr(0, 5), std::string("\x04\x03\x02\x01\x01", 5));
  EXPECT_EQ(b.substr(5, 3), std::string("\x00\x48\x00", 3));  // id 0, size 72
  EXPECT_EQ(b.substr(8, 5), std::string("Hips\0", 5));
  EXPECT_EQ(b.substr(32, 8), std::string("\x00\x00\x00\x00\x00\x00\xf0\x3f", 8));  // 1.0
  EXPECT_EQ(b.substr(72, 8), std::string("\x00\x00\x00\x00\x00\x00\xe0\xbf", 8));  // -0.5
}

TEST(ViconTest, RoundTripSplitsLargeFrames) {
  auto objs = Objects(42);
  auto d = EncodeViconObjectStream(77, objs).value();
  ASSERT_EQ(d.size(), 4u);  // 13 items per 1024-byte datagram
  size_t total = 0;
  for (const std::string& b : d) {
    EXPECT_LE(b.size(), kViconMaxDatagram);
    auto p = ParseViconObjectStream(b).value();
    EXPECT_EQ(p.frame_number, 77u);
    for (const auto& o : p.objects) {
      EXPECT_EQ(o.name, objs[total].name);
      EXPECT_EQ(o.translation_mm[0], objs[total].translation_mm[0]);
      EXPECT_EQ(o.rotation_rad[1], objs[total].rotation_rad[1]);
      ++total;
    }
  }
  EXPECT_EQ(total, 42u);
}

TEST(ViconTest, MalformedDatagramsAreRejectedNotTrusted) {
  auto good = EncodeViconObjectStream(1, Objects(2)).value()[0];
  EXPECT_FALSE(ParseViconObjectStream("").ok());
  EXPECT_FALSE(ParseViconObjectStream(good.substr(0, good.size() - 1)).ok());
  EXPECT_FALSE(ParseViconObjectStream(good + "z").ok());
  std::string bad_size = good;
  bad_size[6] = 10;
  EXPECT_FALSE(ParseViconObjectStream(bad_size).ok());
  std::string many = good;
  many[4] = static_cast<char>(200);
  EXPECT_FALSE(ParseViconObjectStream(many).ok());
  // Every prefix and every single-byte corruption is handled without a crash.
  for (size_t i = 0; i < good.size(); ++i) {
    (void)ParseViconObjectStream(good.substr(0, i));
    std::string c = good;
    c[i] = static_cast<char>(~c[i]);
    (void)ParseViconObjectStream(c);
  }
}

TEST(ViconTest, ReceiverReassemblesFramesFromRealUdp) {
  std::mutex mu;
  std::condition_variable cv;
  std::vector<MocapFrame> frames;
  auto rx = ViconObjectStreamReceiver::Start("127.0.0.1", 0, 42, SystemClock::Get(),
                                             [&](MocapFrame f) {
                                               std::lock_guard<std::mutex> l(mu);
                                               frames.push_back(std::move(f));
                                               cv.notify_all();
                                             });
  ASSERT_TRUE(rx.ok()) << rx.status();
  asio::io_context io;
  asio::ip::udp::socket tx(io, asio::ip::udp::v4());
  const asio::ip::udp::endpoint to(asio::ip::make_address("127.0.0.1"), (*rx)->port());
  tx.send_to(asio::buffer(std::string("garbage")), to);
  for (uint32_t f = 10; f < 13; ++f) {
    const std::vector<std::string> datagrams = EncodeViconObjectStream(f, Objects(42)).value();
    for (const std::string& d : datagrams) {
      tx.send_to(asio::buffer(d), to);
    }
  }
  std::unique_lock<std::mutex> l(mu);
  ASSERT_TRUE(cv.wait_for(l, std::chrono::seconds(5), [&] { return frames.size() == 3; }));
  EXPECT_EQ(frames[0].frame_number, 10u);
  EXPECT_EQ(frames[2].objects.size(), 42u);
  EXPECT_EQ(frames[2].objects[41].name, "A_Seg41");
  l.unlock();
  EXPECT_EQ((*rx)->stats().malformed, 1u);
}

}  // namespace
}  // namespace duet

namespace duet {
namespace {

TEST(ViconTest, UnknownItemTypesAreSkippedAndNonFiniteValuesRefused) {
  std::string d = EncodeViconObjectStream(7, Objects(2)).value()[0];
  // A third item of type 5 with 4 bytes of its own, between the two objects' bytes and the end.
  d[4] = 3;
  d += std::string("\x05\x04\x00" "abcd", 7);
  auto parsed = ParseViconObjectStream(d);
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  EXPECT_EQ(parsed->objects.size(), 2u);
  EXPECT_EQ(parsed->unknown_items, 1);
  // An unknown item whose size runs past the datagram is still an error.
  std::string past = d;
  past[past.size() - 6] = 40;
  EXPECT_FALSE(ParseViconObjectStream(past).ok());
  for (double bad : {std::nan(""), std::numeric_limits<double>::infinity()}) {
    std::vector<MocapObject> objects = Objects(1);
    objects[0].translation_mm[1] = bad;
    auto nan = ParseViconObjectStream(EncodeViconObjectStream(1, objects).value()[0]);
    EXPECT_EQ(nan.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_NE(nan.status().message().find("not finite"), std::string::npos);
  }
}

TEST(ViconTest, ReceiverCountsGapsAndDuplicatesAndIgnoresOtherSources) {
  std::mutex mu;
  std::vector<uint32_t> frames;
  auto rx = ViconObjectStreamReceiver::Start(
      "127.0.0.1", 0, 2, SystemClock::Get(),
      [&](MocapFrame f) {
        std::lock_guard<std::mutex> l(mu);
        frames.push_back(f.frame_number);
      },
      "127.0.0.1");
  ASSERT_TRUE(rx.ok()) << rx.status();
  asio::io_context io;
  asio::ip::udp::socket tracker(io, asio::ip::udp::endpoint(asio::ip::make_address("127.0.0.1"), 0));
  asio::ip::udp::socket stranger(io, asio::ip::udp::endpoint(asio::ip::make_address("127.0.0.2"), 0));
  const asio::ip::udp::endpoint to(asio::ip::make_address("127.0.0.1"), (*rx)->port());
  auto send = [&](asio::ip::udp::socket& s, uint32_t f) { s.send_to(asio::buffer(EncodeViconObjectStream(f, Objects(2)).value()[0]), to); };
  send(tracker, 100);
  send(tracker, 101);
  send(tracker, 101);       // a duplicate
  send(stranger, 102);      // not the Tracker
  send(tracker, 105);       // 102-104 skipped
  send(tracker, 103);       // reordered far behind: late
  send(tracker, 106);
  for (int i = 0; i < 200 && (*rx)->stats().datagrams + (*rx)->stats().foreign < 7; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  const MocapReceiverStats s = (*rx)->stats();
  EXPECT_EQ(s.foreign, 1u);
  EXPECT_EQ(s.late, 2u);
  EXPECT_EQ(s.frame_gaps, 3u);
  std::lock_guard<std::mutex> l(mu);
  EXPECT_EQ(frames, (std::vector<uint32_t>{100, 101, 105, 106}));
  EXPECT_FALSE(ViconObjectStreamReceiver::Start("127.0.0.1", 0, 2, SystemClock::Get(), nullptr, "tracker").ok());
}

}  // namespace
}  // namespace duet

namespace duet {
namespace {

TEST(ViconTest, AJumpInFrameNumbersCountsOnlyWhenTheNextFramesConfirmIt) {
  std::mutex mu;
  std::vector<uint32_t> frames;
  auto rx = ViconObjectStreamReceiver::Start("127.0.0.1", 0, 1, SystemClock::Get(), [&](MocapFrame f) {
    std::lock_guard<std::mutex> l(mu);
    frames.push_back(f.frame_number);
  });
  ASSERT_TRUE(rx.ok());
  asio::io_context io;
  asio::ip::udp::socket tx(io, asio::ip::udp::v4());
  const asio::ip::udp::endpoint to(asio::ip::make_address("127.0.0.1"), (*rx)->port());
  // A spoofed frame number in the middle, then a real restart of the Tracker's count.
  const std::vector<uint32_t> sent = {10, 11, 12, 5'000'000, 13, 14, 100'000, 100'001, 100'002, 100'003};
  for (uint32_t f : sent) tx.send_to(asio::buffer(EncodeViconObjectStream(f, Objects(1)).value()[0]), to);
  for (int i = 0; i < 200 && (*rx)->stats().datagrams < sent.size(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  std::lock_guard<std::mutex> l(mu);
  EXPECT_EQ(frames, (std::vector<uint32_t>{10, 11, 12, 13, 14, 100'000, 100'001, 100'002, 100'003}));
  EXPECT_EQ((*rx)->stats().rejected, 1u);
  EXPECT_EQ((*rx)->stats().restarts, 1u);
}

}  // namespace
}  // namespace duet
