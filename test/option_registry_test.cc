#include "air_hloc/options/option_registry.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>

#include "../src/tools/cli_options.h"
#include "air_hloc/options/localiser_options_registry.h"
#include "support/option_ranges.h"

namespace air_hloc {
namespace {

TEST(OptionRegistry, BindsFieldsAndTakesTheirValuesAsDefaults) {
  int k = 10;
  double ratio = 0.8;
  bool mutual = true;
  std::string name = "x";
  OptionRegistry r;
  r.Add("k", &k, "images");
  r.Add("ratio", &ratio, "Lowe");
  r.Add("mutual", &mutual, "mutual").cli_aliases = {"!--no-mutual"};
  r.Add("some_name", &name, "a name", kNodeOption);
  ASSERT_EQ(r.entries().size(), 4u);
  EXPECT_EQ(std::get<int>(r.Find("k")->default_value), 10);
  EXPECT_EQ(r.Find("some_name")->CliFlag(), "--some-name");
  EXPECT_EQ(r.Find("some_name")->front_ends, static_cast<unsigned>(kNodeOption));
  EXPECT_EQ(r.Find("nothing"), nullptr);
  EXPECT_THROW(r.Add("k", &k, "twice"), std::logic_error);

  std::string error;
  EXPECT_FALSE(r.IsSet("k"));
  ASSERT_TRUE(r.Set("k", OptionValue(7), &error)) << error;
  EXPECT_EQ(k, 7);
  EXPECT_TRUE(r.IsSet("k"));
  ASSERT_TRUE(r.Set("ratio", OptionValue(1), &error)) << error;  // an int where a double goes
  EXPECT_DOUBLE_EQ(ratio, 1.0);
  EXPECT_FALSE(r.Set("k", OptionValue(2.5), &error));  // no silent truncation
  EXPECT_NE(error.find("int"), std::string::npos) << error;
  EXPECT_EQ(k, 7);
  EXPECT_FALSE(r.Set("mutual", OptionValue(std::string("yes")), &error));
  EXPECT_TRUE(mutual);
  EXPECT_FALSE(r.Set("nothing", OptionValue(1), &error));
  EXPECT_NE(error.find("unknown"), std::string::npos) << error;
}

TEST(OptionRegistry, ValueText) {
  EXPECT_EQ(OptionValueText(OptionValue(true)), "true");
  EXPECT_EQ(OptionValueText(OptionValue(10)), "10");
  EXPECT_EQ(OptionValueText(OptionValue(0.85)), "0.85");
  EXPECT_EQ(OptionValueText(OptionValue(std::string("air"))), "air");
  EXPECT_EQ(OptionTypeName(OptionValue(2.0)), "double");
}

TEST(LocaliserOptionsRegistry, EveryNameIsARosNameAndDefaultsAreTheStructs) {
  LocaliserOptions options;
  std::string preset;
  OptionRegistry r;
  RegisterLocaliserOptions(&options, &preset, &r);
  const LocaliserOptions defaults;
  for (const OptionEntry& e : r.entries()) {
    EXPECT_FALSE(e.help.empty()) << e.name;
    for (char c : e.name) EXPECT_TRUE(std::islower(c) || std::isdigit(c) || c == '_') << e.name;
  }
  EXPECT_EQ(std::get<double>(r.Find("ransac_max_error")->default_value), defaults.ransac.max_error);
  EXPECT_EQ(std::get<bool>(r.Find("guided")->default_value), defaults.guided.enabled);
  EXPECT_EQ(std::get<bool>(r.Find("early_exit")->default_value), defaults.early_exit.enabled);
  EXPECT_EQ(std::get<std::string>(r.Find("mode")->default_value), "air");
  // Today's CLI spellings stay.
  EXPECT_EQ(r.Find("ransac_max_error")->cli_aliases,
            std::vector<std::string>{"--ransac-threshold"});
  EXPECT_EQ(r.Find("num_threads")->cli_aliases, std::vector<std::string>{"--threads"});
  EXPECT_EQ(r.Find("early_exit_batch_size")->cli_aliases,
            std::vector<std::string>{"--early-exit-batch"});

  std::string error;
  ASSERT_TRUE(r.Set("mode", OptionValue(std::string("fixed")), &error)) << error;
  EXPECT_EQ(options.air.mode, RetrievalMode::kFixed);
  EXPECT_FALSE(r.Set("mode", OptionValue(std::string("sometimes")), &error));
  EXPECT_NE(error.find("sometimes"), std::string::npos) << error;
  ASSERT_TRUE(r.Set("guided", OptionValue(false), &error)) << error;
  EXPECT_FALSE(options.guided.enabled);
}

TEST(OptionRegistry, RangesAreEnforcedAndShown) {
  double ratio = 0.8;
  int k = 10;
  double free = 0;
  OptionRegistry r;
  r.Add("ratio", &ratio, "Lowe").Min(0, kOpen).Max(1);
  r.Add("k", &k, "images").Min(1);
  r.Add("free", &free, "anything");
  EXPECT_EQ(r.Find("ratio")->range.Text(), "(0, 1]");
  EXPECT_EQ(r.Find("k")->range.Text(), ">= 1");
  EXPECT_EQ(r.Find("free")->range.Text(), "");
  std::string error;
  EXPECT_TRUE(r.Set("ratio", OptionValue(1.0), &error)) << error;
  EXPECT_FALSE(r.Set("ratio", OptionValue(0.0), &error));  // the open bound
  EXPECT_NE(error.find("(0, 1]"), std::string::npos) << error;
  EXPECT_FALSE(r.Set("ratio", OptionValue(std::nan("")), &error));
  EXPECT_FALSE(r.Set("ratio", OptionValue(2), &error));  // an int is ranged as the double
  EXPECT_DOUBLE_EQ(ratio, 1.0);                          // refused values store nothing
  EXPECT_FALSE(r.Set("k", OptionValue(0), &error));
  EXPECT_NE(error.find(">= 1, got 0"), std::string::npos) << error;
  EXPECT_EQ(k, 10);
  EXPECT_FALSE(r.IsSet("k"));
  EXPECT_TRUE(r.Set("free", OptionValue(-1e300), &error)) << error;
  EXPECT_FALSE(r.Set("free", OptionValue(std::numeric_limits<double>::infinity()), &error))
      << "infinities are never in range, bounded or not";
}

struct LocaliserProbe : testing::RangeProbe {
  LocaliserProbe() { RegisterLocaliserOptions(&options, &preset, &r); }
  OptionRegistry* registry() override { return &r; }
  void Check() const override { options.Check(); }
  LocaliserOptions options;
  std::string preset;
  OptionRegistry r;
};

TEST(LocaliserOptionsRegistry, RangesAgreeWithCheck) {
  const int ranged = testing::ExpectRangesAgreeWithCheck(
      [] { return std::make_unique<LocaliserProbe>(); }, testing::LocaliserRangePartners(),
      testing::LocaliserRangeExempt());
  EXPECT_GE(ranged, 30);
}

TEST(ResolveAirOptions, ExplicitGammaOverPresetOverDefaultsAndCalibratedOnlyWhenNoneGiven) {
  const AirOptions eigen = AirOptions::EigenPlacesPreset();
  std::string error;
  {
    LocaliserOptions o;  // nothing given: the map's calibrated thresholds may apply
    ASSERT_TRUE(ResolveAirOptions("", false, false, &o, &error));
    EXPECT_TRUE(o.use_calibrated_thresholds);
    EXPECT_DOUBLE_EQ(o.air.gamma_low, AirOptions().gamma_low);
  }
  {
    LocaliserOptions o;
    ASSERT_TRUE(ResolveAirOptions("eigenplaces", false, false, &o, &error));
    EXPECT_FALSE(o.use_calibrated_thresholds);
    EXPECT_DOUBLE_EQ(o.air.gamma_low, eigen.gamma_low);
    EXPECT_DOUBLE_EQ(o.air.gamma_high, eigen.gamma_high);
  }
  {
    LocaliserOptions o;
    o.air.gamma_low = 0.123;  // given explicitly, before or after the preset
    ASSERT_TRUE(ResolveAirOptions("eigenplaces", true, false, &o, &error));
    EXPECT_DOUBLE_EQ(o.air.gamma_low, 0.123);
    EXPECT_DOUBLE_EQ(o.air.gamma_high, eigen.gamma_high);
    EXPECT_FALSE(o.use_calibrated_thresholds);
  }
  {
    LocaliserOptions o;
    ASSERT_TRUE(ResolveAirOptions("", false, true, &o, &error));
    EXPECT_FALSE(o.use_calibrated_thresholds);
  }
  {
    LocaliserOptions o;
    EXPECT_FALSE(ResolveAirOptions("resnet", false, false, &o, &error));
    EXPECT_NE(error.find("resnet"), std::string::npos) << error;
  }
}

TEST(CliOptions, CanonicalFlagsAliasesAndBoolValues) {
  LocaliserOptions options;
  std::string preset;
  OptionRegistry r;
  RegisterLocaliserOptions(&options, &preset, &r);
  CLI::App app;
  CliOptions cli(&r, &app);
  const char* argv[] = {"tool",           "--ransac-threshold", "6",   "--threads",   "3",
                        "--no-guided",    "--mutual=false",     "--k", "7",           "--mode",
                        "fixed",          "--early-exit-batch", "4",   "--gamma-low", "0.2",
                        "--no-early-exit"};
  ASSERT_NO_THROW(app.parse(static_cast<int>(std::size(argv)), argv));
  std::string error;
  ASSERT_TRUE(cli.Apply(&error)) << error;
  EXPECT_DOUBLE_EQ(options.ransac.max_error, 6.0);
  EXPECT_EQ(options.num_threads, 3);
  EXPECT_FALSE(options.guided.enabled);
  EXPECT_FALSE(options.matcher.mutual);
  EXPECT_EQ(options.air.k, 7);
  EXPECT_EQ(options.air.mode, RetrievalMode::kFixed);
  EXPECT_EQ(options.early_exit.batch_size, 4);
  EXPECT_FALSE(options.early_exit.enabled);
  EXPECT_TRUE(r.IsSet("gamma_low"));
  EXPECT_FALSE(r.IsSet("gamma_high"));
  EXPECT_TRUE(options.escalate_on_failure);  // not given: the default stays
  ASSERT_TRUE(ResolveAirOptions(r, preset, &options, &error));
  EXPECT_FALSE(options.use_calibrated_thresholds);  // an explicit gamma

  LocaliserOptions other;
  OptionRegistry r2;
  RegisterLocaliserOptions(&other, &preset, &r2);
  CLI::App app2;
  CliOptions cli2(&r2, &app2);
  const char* bad[] = {"tool", "--mode", "sometimes"};
  ASSERT_NO_THROW(app2.parse(3, bad));
  EXPECT_FALSE(cli2.Apply(&error));
  EXPECT_NE(error.find("--mode"), std::string::npos) << error;
}

}  // namespace
}  // namespace air_hloc
