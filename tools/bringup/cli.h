#pragma once
// Command-line handling shared by the bring-up tools: --flag VALUE options, bare switches, positional
// words, numbers with ranges, and one way to fail (usage text on stderr, exit status 2).
#include <cstdint>
#include <cstdlib>
#include <iostream>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "ioct/hal/command_line.h"

namespace ioct::tools {

class CommandLine {
 public:
  /// `switches`: flags without a value (e.g. "--raw"). Everything else starting with "--" takes one.
  CommandLine(int argc, char** argv, std::string usage, std::set<std::string> switches)
      : usage_(std::move(usage)) {
    for (int i = 1; i < argc; ++i) {
      const std::string word = argv[i];
      if (word == "--help" || word == "-h") {
        std::cout << usage_;
        std::exit(0);
      }
      if (word.rfind("--", 0) == 0) {
        if (switches.count(word)) {
          switches_.insert(word);
        } else if (i + 1 < argc) {
          values_[word] = argv[++i];
        } else {
          Fail(word + " needs a value");
        }
      } else {
        positional_.push_back(word);
      }
    }
  }

  [[noreturn]] void Fail(const std::string& error) const {
    std::cerr << "error: " << error << "\n\n" << usage_;
    std::exit(2);
  }
  bool Has(const std::string& flag) const { return values_.count(flag) || switches_.count(flag); }
  std::string Get(const std::string& flag, const std::string& fallback = "") const {
    const auto it = values_.find(flag);
    return it == values_.end() ? fallback : it->second;
  }
  std::string Require(const std::string& flag) const {
    if (!values_.count(flag)) Fail(flag + " is required");
    return values_.at(flag);
  }
  double Number(const std::string& flag, double fallback, double low, double high) const {
    if (!values_.count(flag)) return fallback;
    return ParseNumber(flag, values_.at(flag), low, high);
  }
  /// `text` as a number in [low, high] (ioct/hal/command_line.h: the whole text); Fail names `what`,
  /// the text and the range otherwise.
  double ParseNumber(const std::string& what, const std::string& text, double low, double high) const {
    try {
      return hal::ParseNumber(what, text, low, high);
    } catch (const hal::CommandLineError& error) {
      Fail(error.what());
    }
  }
  /// The flag's integer value in [low, high] (decimal, or hexadecimal after "0x"), or `fallback`.
  std::int64_t Integer(const std::string& flag, std::int64_t fallback, std::int64_t low,
                       std::int64_t high) const {
    if (!values_.count(flag)) return fallback;
    return ParseInteger(flag, values_.at(flag), low, high);
  }
  /// `text` as an integer in [low, high] (decimal, or hexadecimal after "0x"); Fail otherwise.
  std::int64_t ParseInteger(const std::string& what, const std::string& text, std::int64_t low,
                            std::int64_t high) const {
    try {
      return hal::ParseInteger(what, text, low, high);
    } catch (const hal::CommandLineError& error) {
      Fail(error.what());
    }
  }
  const std::vector<std::string>& positional() const { return positional_; }

 private:
  std::string usage_;
  std::map<std::string, std::string> values_;
  std::set<std::string> switches_;
  std::vector<std::string> positional_;
};

}  // namespace ioct::tools
