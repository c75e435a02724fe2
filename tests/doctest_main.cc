// The one doctest main of every test executable, with the skip bookkeeping of test_skip.h: a run
// whose test cases were all skipped exits 77 (CTest: Skipped) instead of passing with no assertion.
#define DOCTEST_CONFIG_IMPLEMENT
#include <doctest/doctest.h>

#include <cstdio>
#include <string>
#include <system_error>

#include "test_skip.h"

namespace ioct::test {
namespace {

constexpr int kSkipReturnCode = 77;  // CTest's SKIP_RETURN_CODE of every ioct_doctest test

struct SkipTally {
  std::string current_case;
  bool current_skipped = false;
  unsigned cases_run = 0;
  unsigned cases_skipped = 0;
};

SkipTally& Tally() {
  static SkipTally tally;
  return tally;
}

// Counts the test cases that ran, so main can tell "all skipped" from "some skipped".
struct SkipListener : doctest::IReporter {
  explicit SkipListener(const doctest::ContextOptions&) {}
  void report_query(const doctest::QueryData&) override {}
  void test_run_start() override {}
  void test_run_end(const doctest::TestRunStats&) override {}
  void test_case_start(const doctest::TestCaseData& data) override {
    Tally().current_case = data.m_name;
    Tally().current_skipped = false;
    ++Tally().cases_run;
  }
  void test_case_reenter(const doctest::TestCaseData&) override {}
  void test_case_end(const doctest::CurrentTestCaseStats&) override {}
  void test_case_exception(const doctest::TestCaseException&) override {}
  void subcase_start(const doctest::SubcaseSignature&) override {}
  void subcase_end() override {}
  void log_assert(const doctest::AssertData&) override {}
  void log_message(const doctest::MessageData&) override {}
  void test_case_skipped(const doctest::TestCaseData&) override {}
};

}  // namespace

void Skip(const std::string& reason) {
  SkipTally& tally = Tally();
  std::printf("SKIPPED: %s: %s\n", tally.current_case.c_str(), reason.c_str());
  std::fflush(stdout);
  if (!tally.current_skipped) ++tally.cases_skipped;
  tally.current_skipped = true;
}

bool PresentOrSkip(std::initializer_list<std::filesystem::path> paths, const std::string& what) {
  for (const auto& path : paths) {
    std::error_code error;
    if (!std::filesystem::exists(path, error)) {
      Skip(path.string() + " is not present (" + what + "; set IOCT_DATA_DIR at configure time)");
      return false;
    }
  }
  return true;
}

std::filesystem::path DataDir() { return IOCT_DATA_DIR; }

}  // namespace ioct::test

DOCTEST_REGISTER_LISTENER("ioct_skip", 1, ioct::test::SkipListener);

int main(int argc, char** argv) {
  doctest::Context context(argc, argv);
  const int result = context.run();
  if (context.shouldExit()) return result;
  const ioct::test::SkipTally& tally = ioct::test::Tally();
  if (result == 0 && tally.cases_run > 0 && tally.cases_skipped == tally.cases_run) {
    return ioct::test::kSkipReturnCode;
  }
  return result;
}
