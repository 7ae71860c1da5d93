// The argument reader every flashmat program uses: both value spellings, switches, aliases,
// positionals, numbers in range, and each refusal naming the option.
#include "flashmat/base/args.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <string>
#include <vector>

namespace flashmat::args {
namespace {

const ArgSpec kSpec{{"--url", "--count", "--rate"}, {"--wait"}, {{"-o", "--url"}}, true};

std::string refusal(const std::vector<std::string>& list, const ArgSpec& spec = kSpec) {
  try {
    parse_args(list, spec);
  } catch (const UsageError& e) {
    return e.what();
  }
  return "(accepted)";
}

TEST(Args, ReadsBothValueSpellingsSwitchesAliasesAndPositionals) {
  const ParsedArgs a =
      parse_args({"photo.jpg", "--url=http://x", "--count", "3", "--wait", "-o", "later", "b"},
                 kSpec);
  EXPECT_EQ(a.positional, (std::vector<std::string>{"photo.jpg", "b"}));
  EXPECT_EQ(a.value("--url"), "later");  // the alias, given last, wins
  EXPECT_EQ(a.number("--count", 0, 0, 10), 3);
  EXPECT_TRUE(a.flag("--wait"));
  EXPECT_FALSE(a.has("--rate"));
  EXPECT_EQ(a.number("--rate", 1.5, 0.0, 2.0), 1.5);  // absent: the fallback, unchecked
  EXPECT_EQ(a.value("--rate", "none"), "none");
}

TEST(Args, SwitchesTakeAnExplicitTruthValue) {
  EXPECT_FALSE(parse_args({"--wait=no"}, kSpec).flag("--wait"));
  EXPECT_EQ(parse_args({"--wait=no"}, kSpec).switches.at("--wait"), false);
  EXPECT_TRUE(parse_args({"--wait=no", "--wait"}, kSpec).flag("--wait"));
  EXPECT_EQ(refusal({"--wait=maybe"}), "--wait must be true or false, got 'maybe'");
}

TEST(Args, EmptyInlineValueIsAValue) {
  const ParsedArgs a = parse_args({"--url="}, kSpec);
  EXPECT_TRUE(a.has("--url"));
  EXPECT_EQ(a.value("--url", "fallback"), "");
}

TEST(Args, RefusesUnknownOptionsMissingValuesAndStrayArguments) {
  EXPECT_EQ(refusal({"--colour", "red"}), "unknown option '--colour'");
  EXPECT_EQ(refusal({"--count"}), "--count needs a value");
  ArgSpec no_positionals = kSpec;
  no_positionals.positionals = false;
  EXPECT_EQ(refusal({"stray"}, no_positionals), "unexpected argument 'stray'");
  EXPECT_EQ(refusal({"-"}), "(accepted)");  // "-" (stdin by convention) is a positional
}

TEST(Args, NumbersMustBeWholeAndInRange) {
  EXPECT_EQ(parse_number<int>("--n", "-4", -5, 5), -4);
  EXPECT_DOUBLE_EQ(parse_number("--x", "2.5e-3", 0.0, 1.0), 2.5e-3);
  EXPECT_EQ(parse_number<uint64_t>("--seed", "18446744073709551615", 0, UINT64_MAX),
            UINT64_MAX);
  for (const std::string bad : {"", "3x", " 3", "+3", "0x10", "11", "nan", "1e400"}) {
    try {
      parse_number<double>("--n", bad, 0.0, 10.0);
      ADD_FAILURE() << "accepted '" << bad << "'";
    } catch (const UsageError& e) {
      EXPECT_EQ(std::string(e.what()), "--n expects a number in [0, 10], got '" + bad + "'");
    }
  }
  const ParsedArgs a = parse_args({"--count", "11"}, kSpec);
  EXPECT_THROW(a.number("--count", 0, 0, 10), UsageError);
}

TEST(Args, JoinUnitesOptionSets) {
  EXPECT_EQ(join({{"--a", "--b"}, {"--b", "--c"}}), (std::set<std::string>{"--a", "--b", "--c"}));
}

}  // namespace
}  // namespace flashmat::args
