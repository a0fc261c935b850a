// One vocabulary (issue 8): every command's --help is compared with the README's "Commands" section, so that no
// command can drift from it: the same options with the same argument forms as its command line there, shared option
// names only from the vocabulary table (with the table's form), no retired name, a unit suffix on every real-valued
// option, and a --help that ends with real examples.
#include <gtest/gtest.h>

#include <filesystem>
#include <map>
#include <regex>
#include <set>
#include <sstream>

#include "cli_util.hpp"
#include "command.hpp"

namespace fs = std::filesystem;

namespace {

const std::string kSrc = STIFFSCOPE_SOURCE_DIR;
using Forms = std::map<std::string, std::string>;  // option -> argument form ("" for a flag)

struct Readme {
  Forms vocabulary;                           // the table
  std::map<std::string, Forms> commands;      // command -> its command line's options
  std::set<std::string> retired, units, dimensionless;
};

std::string section(const std::string& text, const std::string& heading) {
  const size_t a = text.find("\n" + heading + "\n");
  if (a == std::string::npos) return "";
  const size_t b = text.find("\n## ", a + 1);
  return text.substr(a, b == std::string::npos ? std::string::npos : b - a);
}

std::vector<std::string> code_spans(const std::string& s) {
  std::vector<std::string> v;
  for (size_t a = s.find('`'); a != std::string::npos; a = s.find('`', a + 1)) {
    const size_t b = s.find('`', a + 1);
    if (b == std::string::npos) break;
    std::string span = s.substr(a + 1, b - a - 1);
    for (size_t k; (k = span.find("\\|")) != std::string::npos;) span.replace(k, 2, "|");
    v.push_back(span);
    a = b;
  }
  return v;
}

// "--plan NAME|FILE --json FILE [--quick]" -> {--plan: NAME|FILE, --json: FILE, --quick: ""}
Forms options_of(std::string line) {
  for (char& c : line)
    if (c == '[' || c == ']') c = ' ';
  std::istringstream in(line);
  std::vector<std::string> t;
  for (std::string w; in >> w;) t.push_back(w);
  Forms f;
  for (size_t i = 0; i < t.size(); ++i) {
    if (t[i].rfind("--", 0) != 0) continue;
    const bool has_form = i + 1 < t.size() && t[i + 1].rfind("--", 0) != 0 && t[i + 1] != "|" && t[i + 1] != "&&" && t[i + 1] != ">";
    f[t[i]] = has_form ? t[i + 1] : "";
  }
  return f;
}

Readme parse_readme() {
  Readme r;
  const std::string text = stiffscope_test::slurp(std::string(STIFFSCOPE_SOURCE_DIR) + "/README.md");
  const std::string cmds = section(text, "## Commands");
  std::istringstream in(cmds);
  bool list = false;
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("| `--", 0) == 0) {
      const auto spans = code_spans(line);
      for (const auto& [o, form] : options_of(spans.at(0))) r.vocabulary[o] = form;
    } else if (line.rfind("Retired names", 0) == 0) {
      // "`--library` and identify's `--effects` (now `--candidates`)": the retired ones are the spans before "(now"
      std::string rest = line;
      for (size_t now; (now = rest.find("(now ")) != std::string::npos;) {
        for (const auto& s : code_spans(rest.substr(0, now)))
          if (s != "--effects") r.retired.insert(s);  // --effects is retired in identify only (it names an effects file elsewhere)
        rest = rest.substr(rest.find(')', now) + 1);
      }
    } else if (line.rfind("Units are suffixes", 0) == 0) {
      const size_t d = line.find("Dimensionless");
      for (const auto& s : code_spans(line.substr(0, d))) r.units.insert(s);
      for (const auto& s : code_spans(line.substr(d))) r.dimensionless.insert(s);
    } else if (line.rfind("The commands", 0) == 0) {
      list = true;
    } else if (list && line.rfind("- ", 0) == 0) {
      for (const std::string& span : code_spans(line)) {
        if (span.rfind("stiffscope ", 0) != 0) continue;
        std::istringstream w(span.substr(11));
        std::string name;
        w >> name;
        if (!r.commands.count(name)) r.commands[name] = options_of(span.substr(11 + name.size()));  // the first: its command line
      }
    }
  }
  return r;
}

struct Help {
  Forms options;
  std::vector<std::string> examples;
};

// `stiffscope CMD --help`: the Options section (CLI11's layout) and the examples of the footer.
Help help_of(const std::string& cmd) {
  const fs::path cap = stiffscope_test::scratch_dir("stiffscope_vocabulary_help");
  const stiffscope_test::CliRun r = stiffscope_test::run_in_fork({cmd, "--help"}, cap);
  fs::remove_all(cap);
  EXPECT_EQ(r.code, 0) << cmd;
  Help h;
  std::istringstream in(r.out);
  enum { None, Options, Examples } part = None;
  const std::regex opt(R"(^  (?:-\w,)?(--[a-z0-9-]+)(?: ([^ \t]+))?(?: REQUIRED)?(?:\s|$))");
  for (std::string line; std::getline(in, line);) {
    if (line == "Options:") part = Options;
    else if (line == "Examples:") part = Examples;
    else if (line.empty() || line.back() == ':') part = line.empty() && part == Options ? None : part;
    std::smatch m;
    if (part == Options && std::regex_search(line, m, opt) && m[1] != "--help") {
      std::string form = m[2];
      if (form == "REQUIRED") form.clear();
      h.options[m[1]] = form;
    }
    if (part == Examples && line.rfind("  stiffscope ", 0) == 0) h.examples.push_back(line.substr(2));
    if (part == Examples && line.empty() && !h.examples.empty()) part = None;
  }
  return h;
}

bool enumeration(const std::string& form) {  // "vjm|sma": lowercase choices, a command may offer its own
  return form.find('|') != std::string::npos && std::none_of(form.begin(), form.end(), ::isupper);
}

class Vocabulary : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    readme = new Readme(parse_readme());
    helps = new std::map<std::string, Help>;
    for (const auto& c : stiffscope::app::command_table()) (*helps)[c.name] = help_of(c.name);
  }
  static Readme* readme;
  static std::map<std::string, Help>* helps;
};
Readme* Vocabulary::readme = nullptr;
std::map<std::string, Help>* Vocabulary::helps = nullptr;

TEST_F(Vocabulary, TheReadmeSectionParses) {
  // the parser sees the table and the command lines (a test of the test: these must not be empty)
  EXPECT_GE(readme->vocabulary.size(), 15u);
  EXPECT_EQ(readme->vocabulary.at("--plan"), "NAME|FILE");
  EXPECT_EQ(readme->vocabulary.at("--keep"), "");
  EXPECT_TRUE(readme->retired.count("--library"));
  EXPECT_TRUE(readme->units.count("-mm"));
  EXPECT_GE(readme->commands.size(), helps->size());
}

TEST_F(Vocabulary, EveryCommandsHelpMatchesItsReadmeCommandLine) {
  for (const auto& [cmd, h] : *helps) {
    ASSERT_TRUE(readme->commands.count(cmd)) << "README's Commands section has no line for stiffscope " << cmd;
    EXPECT_EQ(h.options, readme->commands.at(cmd)) << "stiffscope " << cmd << " --help differs from its README line";
  }
}

TEST_F(Vocabulary, SharedNamesComeFromTheTableWithTheTablesForm) {
  std::map<std::string, std::set<std::string>> users;
  for (const auto& [cmd, h] : *helps)
    for (const auto& [o, form] : h.options) {
      users[o].insert(cmd);
      EXPECT_FALSE(readme->retired.count(o)) << cmd << " offers the retired name " << o;
      if (!readme->vocabulary.count(o)) continue;
      const std::string& want = readme->vocabulary.at(o);
      if (!(enumeration(want) && enumeration(form))) {
        EXPECT_EQ(form, want) << "stiffscope " << cmd << " " << o;
      }
    }
  for (const auto& [o, cmds] : users) {
    if (cmds.size() > 1) {
      EXPECT_TRUE(readme->vocabulary.count(o)) << o << " is used by " << cmds.size()
                                               << " commands but is not in the README's vocabulary table";
    }
  }
}

TEST_F(Vocabulary, RealNumbersCarryTheirUnitInTheName) {
  for (const auto& [cmd, h] : *helps)
    for (const auto& [o, form] : h.options) {
      if (form != "X") continue;
      bool suffix = readme->dimensionless.count(o) > 0;
      for (const auto& u : readme->units) suffix = suffix || (o.size() > u.size() && o.compare(o.size() - u.size(), u.size(), u) == 0);
      EXPECT_TRUE(suffix) << "stiffscope " << cmd << " " << o << " takes a number but its name has no unit suffix";
    }
}

TEST_F(Vocabulary, EveryHelpEndsWithRealExamples) {
  for (const auto& [cmd, h] : *helps) {
    ASSERT_FALSE(h.examples.empty()) << "stiffscope " << cmd << " --help has no example";
    EXPECT_LE(h.examples.size(), 2u) << cmd;
    for (const std::string& ex : h.examples) {
      std::istringstream w(ex);
      std::string prog, name;
      w >> prog >> name;
      ASSERT_TRUE(helps->count(name)) << ex;
      for (const auto& [o, form] : options_of(ex.substr(prog.size() + 1 + name.size()))) {
        ASSERT_TRUE(helps->at(name).options.count(o)) << ex << ": " << o << " is not an option of " << name;
        EXPECT_EQ(form.empty(), helps->at(name).options.at(o).empty()) << ex << ": " << o;
        // named plans, effect sets and shipped files in examples exist
        std::string must_exist;
        if (o == "--plan" && form.find('/') == std::string::npos) must_exist = kSrc + "/config/plans/" + form + ".yaml";
        if (o == "--effects" && form.find('/') == std::string::npos) must_exist = kSrc + "/config/effects/" + form + ".yaml";
        if (form.rfind("config/", 0) == 0) must_exist = kSrc + "/" + form;
        if (form.rfind("../shared/", 0) == 0) must_exist = std::string(STIFFSCOPE_SHARED_DIR) + "/" + form.substr(10);
        EXPECT_TRUE(must_exist.empty() || fs::exists(must_exist)) << ex << ": " << must_exist;
      }
    }
  }
}

TEST_F(Vocabulary, CandidateNamesAreListedWhereCandidatesAreTaken) {
  const fs::path cap = stiffscope_test::scratch_dir("stiffscope_vocabulary_candidates");
  for (const std::string cmd : {"diagnose", "identify"}) {
    const stiffscope_test::CliRun r = stiffscope_test::run_in_fork({cmd, "--help"}, cap);
    EXPECT_NE(r.out.find("stiffscope candidates"), std::string::npos) << cmd;
    EXPECT_NE(r.out.find("j1_rz_all, j5_tilt_all"), std::string::npos) << cmd;
    EXPECT_NE(r.out.find("gravity_backlash_j1_leg3"), std::string::npos) << cmd;
  }
  const stiffscope_test::CliRun c = stiffscope_test::run_in_fork({"candidates"}, cap);
  EXPECT_EQ(c.code, 0);
  EXPECT_NE(c.out.find("clearance"), std::string::npos);
  EXPECT_NE(c.out.find("(0.01 mm)"), std::string::npos);  // the parameters' units
  fs::remove_all(cap);
}

TEST_F(Vocabulary, CompensateWritesItsMapThroughAFileOptionNotTheFolderOne) {
  // --out names a folder everywhere; the one map file compensate writes has its own name, in the table as a FILE.
  const Help& h = helps->at("compensate");
  EXPECT_FALSE(h.options.count("--out"));
  EXPECT_EQ(h.options.at("--map-out"), "FILE");
  EXPECT_EQ(readme->vocabulary.at("--map-out"), "FILE");
  EXPECT_EQ(readme->vocabulary.at("--out"), "DIR");
  EXPECT_EQ(h.options.at("--trajectory"), "FILE|-");
}

TEST(VocabularyReadme, MentionsVersion) {
  const std::string text = stiffscope_test::slurp(std::string(STIFFSCOPE_SOURCE_DIR) + "/README.md");
  EXPECT_NE(section(text, "## Commands").find("`stiffscope version`"), std::string::npos);
}

}  // namespace
