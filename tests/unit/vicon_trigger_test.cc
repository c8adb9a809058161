// The Vicon capture trigger's XML and its UDP endpoint on loopback.

#include <gtest/gtest.h>

#include <chrono>
#include <mutex>
#include <thread>

#include "asio.hpp"
#include "daemon/config.h"
#include "duet/drivers/vicon_trigger.h"

namespace duet {
namespace {

// The layout of the documented CaptureStart and CaptureStop (reference/protocols.md 1.3-1.4),
// pretty-printed as in the documentation and NUL-terminated as Vicon sends it.
constexpr char kDocumentedStart[] =
    "<?xml version=\"1.0\" encoding=\"UTF-8\" standalone=\"no\" ?>\n"
    "<CaptureStart>\n"
    "  <Name VALUE=\"ROM_A_01\"/>\n"
    "  <Notes VALUE=\"range of motion\"/>\n"
    "  <Description VALUE=\"\"/>\n"
    "  <DatabasePath VALUE=\"D:/Shogun/Capture Day 1\"/>\n"
    "  <Delay VALUE=\"33\"/>\n"
    "  <PacketID VALUE=\"33360\"/>\n"
    "</CaptureStart>";
constexpr char kDocumentedStop[] =
    "<?xml version=\"1.0\" encoding=\"UTF-8\" standalone=\"no\" ?>"
    "<CaptureStop RESULT=\"SUCCESS\"><Name VALUE=\"ROM_A_01\"/><DatabasePath VALUE=\"D:/Shogun/Capture Day 1\"/>"
    "<Delay VALUE=\"0\"/><PacketID VALUE=\"33361\"/></CaptureStop>";

std::string WithNul(const char* s) { return std::string(s) + std::string(1, '\0'); }

TEST(ViconTriggerTest, ParsesTheDocumentedPackets) {
  auto start = ParseViconTrigger(WithNul(kDocumentedStart));
  ASSERT_TRUE(start.ok()) << start.status();
  EXPECT_EQ(start->type, ViconTrigger::Type::kStart);
  EXPECT_EQ(start->name, "ROM_A_01");
  EXPECT_EQ(start->notes, "range of motion");
  EXPECT_EQ(start->database_path, "D:/Shogun/Capture Day 1");
  EXPECT_EQ(start->delay_ms, 33);
  EXPECT_EQ(start->packet_id, 33360);
  auto stop = ParseViconTrigger(WithNul(kDocumentedStop));
  ASSERT_TRUE(stop.ok()) << stop.status();
  EXPECT_EQ(stop->type, ViconTrigger::Type::kStop);
  EXPECT_EQ(stop->result, "SUCCESS");
  EXPECT_EQ(stop->packet_id, 33361);
}

TEST(ViconTriggerTest, WhatItSendsReadsBackAndFitsOnePacket) {
  ViconTrigger t;
  t.type = ViconTrigger::Type::kStart;
  t.name = "2026-12-16/scene <4> & \"more\"";
  t.notes = "line\x01one";
  t.delay_ms = 120;
  t.packet_id = 7;
  auto bytes = FormatViconTrigger(t);
  ASSERT_TRUE(bytes.ok());
  EXPECT_EQ(bytes->back(), '\0');
  auto back = ParseViconTrigger(*bytes);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->name, t.name);
  EXPECT_EQ(back->notes, "line one");  // XML cannot carry control characters
  EXPECT_EQ(back->delay_ms, 120);
  t.type = ViconTrigger::Type::kStop;
  t.result = "CANCEL";
  auto stop = ParseViconTrigger(FormatViconTrigger(t).value());
  ASSERT_TRUE(stop.ok());
  EXPECT_EQ(stop->result, "CANCEL");
  t.type = ViconTrigger::Type::kStart;
  t.description = std::string(2000, 'x');
  EXPECT_EQ(FormatViconTrigger(t).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(ViconTriggerTest, MalformedAndTruncatedPacketsAreRefusedWithAReason) {
  const std::string start = WithNul(kDocumentedStart);
  for (size_t cut : {size_t{10}, size_t{60}, start.size() / 2, start.size() - 20}) {
    EXPECT_FALSE(ParseViconTrigger(start.substr(0, cut)).ok()) << cut;
  }
  auto msg = [](const std::string& x) { return std::string(ParseViconTrigger(x).status().message()); };
  EXPECT_NE(msg("").find("empty"), std::string::npos);
  EXPECT_NE(msg("<CaptureBegin><PacketID VALUE=\"1\"/></CaptureBegin>").find("CaptureBegin"), std::string::npos);
  EXPECT_NE(msg("<CaptureStart><Name VALUE=\"a\"/></CaptureStart>").find("PacketID"), std::string::npos);
  EXPECT_NE(msg("<CaptureStart><PacketID VALUE=\"x1\"/></CaptureStart>").find("PacketID"), std::string::npos);
  EXPECT_NE(msg("<CaptureStart><PacketID VALUE=\"1\"/><Delay VALUE=\"-5\"/></CaptureStart>").find("Delay"), std::string::npos);
  EXPECT_NE(msg("<CaptureStop><PacketID VALUE=\"1\"/></CaptureStop>").find("RESULT"), std::string::npos);
  EXPECT_NE(msg("<CaptureStart><Name><Deep VALUE=\"1\"/></Name><PacketID VALUE=\"1\"/></CaptureStart>").find("nested"),
            std::string::npos);
  EXPECT_NE(msg("<!DOCTYPE x [<!ENTITY a \"aaaa\">]><CaptureStart><Name VALUE=\"&a;\"/><PacketID VALUE=\"1\"/></CaptureStart>")
                .find("DOCTYPE"),
            std::string::npos);
  EXPECT_FALSE(ParseViconTrigger(std::string("<CaptureStart>\0<PacketID VALUE=\"1\"/></CaptureStart>", 51)).ok());
}

TEST(ViconTriggerTest, AnEndpointReceivesOnLoopbackAndIgnoresRepeatedPacketIds) {
  std::mutex mu;
  std::vector<ViconTrigger> got;
  auto rx = ViconTriggerEndpoint::Start({}, "127.0.0.1:0", SystemClock::Get(),
                                        [&](const ViconTrigger& t, const std::string& source, MonoNs) {
                                          std::lock_guard<std::mutex> lock(mu);
                                          EXPECT_EQ(source.rfind("127.0.0.1:", 0), 0u);
                                          got.push_back(t);
                                        });
  ASSERT_TRUE(rx.ok()) << rx.status();
  const uint16_t port = (*rx)->listen_port();
  ASSERT_NE(port, 0);
  auto tx = ViconTriggerEndpoint::Start({"127.0.0.1:" + std::to_string(port)}, "", SystemClock::Get(), nullptr);
  ASSERT_TRUE(tx.ok());
  ViconTrigger t;
  t.name = "take";
  auto id1 = (*tx)->Send(t);
  auto id2 = (*tx)->Send(t);
  ASSERT_TRUE(id1.ok() && id2.ok());
  EXPECT_EQ(*id2, *id1 + 1);  // a fresh PacketID per packet
  // The same packet twice (two network paths), and garbage.
  asio::io_context io;
  asio::ip::udp::socket raw(io, asio::ip::udp::endpoint(asio::ip::udp::v4(), 0));
  const asio::ip::udp::endpoint to(asio::ip::make_address("127.0.0.1"), port);
  const std::string documented = WithNul(kDocumentedStart);
  raw.send_to(asio::buffer(documented), to);
  raw.send_to(asio::buffer(documented), to);
  raw.send_to(asio::buffer(std::string("<CaptureStart")), to);
  for (int i = 0; i < 200 && (*rx)->stats().received < 5; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  const ViconTriggerStats s = (*rx)->stats();
  EXPECT_EQ(s.received, 5u);
  EXPECT_EQ(s.duplicates, 1u);
  EXPECT_EQ(s.malformed, 1u);
  std::lock_guard<std::mutex> lock(mu);
  ASSERT_EQ(got.size(), 3u);
  EXPECT_EQ(got[0].packet_id, *id1);
  EXPECT_EQ(got[2].name, "ROM_A_01");
  EXPECT_EQ((*tx)->stats().sent, 2u);
}

}  // namespace
}  // namespace duet

namespace duet {
namespace {

TEST(ViconTriggerTest, TheTriggersBlockIsCheckedKeyByKey) {
  auto ok = ParseStudioConfig(R"({"triggers": {"vicon": {"send": ["192.168.10.2:30", "vicon-pc:30"], "listen": "0.0.0.0:30",
                                                          "database_path": "D:/Day1"}}})");
  ASSERT_TRUE(ok.ok()) << ok.status();
  EXPECT_EQ(ok->vicon_triggers.send.size(), 2u);
  EXPECT_EQ(ok->vicon_triggers.listen, "0.0.0.0:30");
  EXPECT_TRUE(ok->vicon_triggers.enabled());
  EXPECT_FALSE(ParseStudioConfig("{}")->vicon_triggers.enabled());
  auto msg = [](const std::string& j) { return std::string(ParseStudioConfig(j).status().message()); };
  EXPECT_NE(msg(R"({"triggers": {"vicon": {"send": ["vicon-pc"]}}})").find("triggers.vicon.send[0]"), std::string::npos);
  EXPECT_NE(msg(R"({"triggers": {"vicon": {"send": "a:30"}}})").find("triggers.vicon.send"), std::string::npos);
  EXPECT_NE(msg(R"({"triggers": {"vicon": {"listen": "0.0.0.0:99999"}}})").find("triggers.vicon.listen"), std::string::npos);
  EXPECT_NE(msg(R"({"triggers": {"vicon": {"port": 30}}})").find("triggers.vicon.port"), std::string::npos);
  EXPECT_NE(msg(R"({"triggers": {"qualisys": {}}})").find("triggers.qualisys"), std::string::npos);
}

}  // namespace
}  // namespace duet
