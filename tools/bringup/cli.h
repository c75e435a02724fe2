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
  double ParseNumber(const std::string& what, const std::string& text, double low, double high) const {
    char* end = nullptr;
    const bool hex = text.rfind("0x", 0) == 0 || text.rfind("0X", 0) == 0;
    const double value =
        hex ? static_cast<double>(std::strtoull(text.c_str(), &end, 16)) : std::strtod(text.c_str(), &end);
    if (text.empty() || end == nullptr || *end != '\0' || !(value >= low && value <= high)) {
      Fail(what + " '" + text + "': expected a number in " + Format(low) + ".." + Format(high));
    }
    return value;
  }
  const std::vector<std::string>& positional() const { return positional_; }

 private:
  static std::string Format(double value) {
    std::string text = std::to_string(value);
    text.erase(text.find_last_not_of('0') + 1);
    if (!text.empty() && text.back() == '.') text.pop_back();
    return text;
  }
  std::string usage_;
  std::map<std::string, std::string> values_;
  std::set<std::string> switches_;
  std::vector<std::string> positional_;
};

}  // namespace ioct::tools
