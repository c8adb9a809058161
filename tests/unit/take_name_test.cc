#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "daemon/core/take.h"

namespace duet {
namespace {

using ::testing::HasSubstr;

TEST(TakeNameTemplateTest, TheDefaultNamesFoldersAsBefore) {
  const TakeNameTemplate& t = TakeNameTemplate::Default();
  EXPECT_EQ(t.text(), "{slate}_{take:03}");
  for (int n : {1, 7, 999, 1000, 9999}) {
    EXPECT_EQ(t.Render({{"slate", "num"}}, n).value(), TakeFolderName("num", n)) << n;
  }
  for (const char* folder : {"num_001", "num_999", "num_1000", "num_0007", "num_10000", "num_000", "numb_001", "num_001_copy", "num_12"}) {
    EXPECT_EQ(t.NumberOf(folder, {{"slate", "num"}}), TakeNumberOfFolder(folder, "num")) << folder;
  }
  EXPECT_TRUE(t.Matches("scene 4_012"));
  EXPECT_FALSE(t.Matches("num_12"));
  EXPECT_FALSE(t.Matches("num_10000"));
  EXPECT_FALSE(t.Matches("../x_001"));
}

TEST(TakeNameTemplateTest, ShotAndScenarioFieldsWithTheirNumber) {
  auto t = TakeNameTemplate::Parse("{shot}_{emotion}-t{take:02}");
  ASSERT_TRUE(t.ok()) << t.status();
  const std::map<std::string, std::string> fields = {{"slate", "x"}, {"shot", "s051"}, {"emotion", "anger"}};
  EXPECT_EQ(t->Render(fields, 3).value(), "s051_anger-t03");
  EXPECT_EQ(t->Render(fields, 120).value(), "s051_anger-t120");
  EXPECT_EQ(t->NumberOf("s051_anger-t03", fields), 3);
  EXPECT_EQ(t->NumberOf("s051_anger-t120", fields), 120);
  EXPECT_FALSE(t->NumberOf("s051_anger-t003", fields));  // more zeros than the width asks
  EXPECT_FALSE(t->NumberOf("s051_joy-t03", fields));     // another emotion's take
  EXPECT_TRUE(t->Matches("s7_fear-t11"));
  EXPECT_FALSE(t->Matches("s7_fear-t1"));
  // A field value a folder name may not hold, or one the take does not have, refuses the name.
  auto slash = t->Render({{"shot", "s1"}, {"emotion", "anger/fear"}}, 1);
  ASSERT_FALSE(slash.ok());
  EXPECT_THAT(std::string(slash.status().message()), HasSubstr("field {emotion} is 'anger/fear', which holds '/'"));
  auto missing = t->Render({{"shot", "s1"}}, 1);
  ASSERT_FALSE(missing.ok());
  EXPECT_THAT(std::string(missing.status().message()), HasSubstr("needs {emotion}"));
}

TEST(TakeNameTemplateTest, BadTemplatesAreRefusedSayingWhy) {
  struct Case {
    const char* text;
    const char* why;
  } cases[] = {
      {"{slate}", "needs {take}"},
      {"{take}_{take}", "needs {take}"},
      {"{slate}{take}", "side by side"},
      {"{slate_{take}", "field 'slate_{take'"},
      {"{slate}/{take}", "'/'"},
      {"{take:3}", "width is :01 to :04"},
      {"{shot:02}_{take}", "only {take} has a width"},
      {".{slate}_{take}", "may not start with '.'"},
      {"{Slate}_{take}", "field 'Slate'"},
      {"{slate}_{take}}", "without its '{'"},
  };
  for (const Case& c : cases) {
    auto t = TakeNameTemplate::Parse(c.text);
    ASSERT_FALSE(t.ok()) << c.text;
    EXPECT_THAT(std::string(t.status().message()), HasSubstr(c.why)) << c.text;
  }
}

}  // namespace
}  // namespace duet
