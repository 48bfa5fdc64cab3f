#include "../../src/config/yaml_reader.hpp"

#include <gtest/gtest.h>

#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>

namespace softankle::config {
namespace {

const Problem* find_key(const YamlReader& r, const std::string& key) {
  for (const auto& p : r.problems()) {
    if (p.key == key) return &p;
  }
  return nullptr;
}

std::string messages(const YamlReader& r) {
  std::string s;
  for (const auto& p : r.problems()) s += p.message() + "\n";
  return s;
}

TEST(YamlReaderRange, ContainsHonoursOpenAndClosedEndsAndRejectsNonFinite) {
  EXPECT_TRUE(closed(0.0, 1.0).contains(0.0));
  EXPECT_TRUE(closed(0.0, 1.0).contains(1.0));
  EXPECT_FALSE(open(0.0, 1.0).contains(0.0));
  EXPECT_FALSE(open(0.0, 1.0).contains(1.0));
  EXPECT_TRUE(right_open(0.0, 0.3).contains(0.0));
  EXPECT_FALSE(right_open(0.0, 0.3).contains(0.3));
  EXPECT_FALSE(left_open(0.0, 1.0).contains(0.0));
  EXPECT_TRUE(positive().contains(1e300));
  EXPECT_FALSE(positive().contains(0.0));
  EXPECT_TRUE(non_negative().contains(0.0));
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  for (const Range& r : {closed(0.0, 1.0), positive(), non_negative(), any_finite()}) {
    EXPECT_FALSE(r.contains(nan));
    EXPECT_FALSE(r.contains(inf));
    EXPECT_FALSE(r.contains(-inf));
  }
}

TEST(YamlReaderRange, DescribeAndFormat) {
  EXPECT_EQ(right_open(0.0, 0.3).describe(), "a number in [0, 0.3)");
  EXPECT_EQ(left_open(0.0, 100.0).describe(), "a number in (0, 100]");
  EXPECT_EQ(positive().describe(), "a number > 0");
  EXPECT_EQ(non_negative().describe(), "a number >= 0");
  EXPECT_EQ(any_finite().describe(), "a finite number");
  EXPECT_EQ(format_number(0.1), "0.1");
  EXPECT_EQ(format_number(1e-4), "0.0001");
  EXPECT_EQ(format_number(1e5), "100000");
  EXPECT_EQ(format_number(-4.35573), "-4.35573");
  EXPECT_EQ(format_number(1e-9), "1e-09");
  EXPECT_EQ(format_number(5e-5), "5e-05");
  EXPECT_EQ(format_number(1e16), "1e+16");
  EXPECT_EQ(format_number(-0.9999999999999998, 6), "-1");
  EXPECT_EQ(format_number(1234567.0, 6), "1234570");
  EXPECT_EQ(format_number(1.0 / 3.0), "0.3333333333333333");
  EXPECT_EQ(std::stod(format_number(1.0 / 3.0)), 1.0 / 3.0);  // round-trips
  EXPECT_EQ(format_number(std::numeric_limits<double>::quiet_NaN()), ".nan");
}

TEST(YamlReader, DottedKeysAndIndicesWalkTheDocument) {
  YamlReader r = YamlReader::from_text(
      "a:\n  b:\n    c: 2.5\n  list:\n    - {x: 1}\n    - {x: 2}\n  v: [1, 2, 3]\n", "t.yaml");
  ASSERT_TRUE(r.loaded());
  EXPECT_EQ(r.number(r.root(), "a.b.c", any_finite()), 2.5);
  EXPECT_EQ(r.integer(r.root(), "a.list[1].x", 0, 10), 2);
  const Node a = r.map(r.root(), "a");
  EXPECT_EQ(a.key, "a");
  EXPECT_EQ(r.number(a, "v[2]", any_finite()), 3.0);
  const std::vector<Node> items = r.list(a, "list", 1, 5);
  ASSERT_EQ(items.size(), 2u);
  EXPECT_EQ(items[1].key, "a.list[1]");
  EXPECT_EQ(r.integer(items[0], "x", 0, 10), 1);
  EXPECT_EQ(r.vec3(a, "v", any_finite()), Vec3(1, 2, 3));
  EXPECT_NO_THROW(r.throw_if_problems()) << messages(r);
}

TEST(YamlReader, ProblemsCarryFileFullKeyValueLineAndRange) {
  YamlReader r = YamlReader::from_text("outer:\n  inner:\n    x: 7\n", "t.yaml");
  const Node inner = r.map(r.map(r.root(), "outer"), "inner");
  EXPECT_TRUE(std::isnan(r.number(inner, "x", closed(0.0, 1.0))));  // placeholder
  ASSERT_EQ(r.problem_count(), 1u);
  const Problem& p = r.problems()[0];
  EXPECT_EQ(p.file, "t.yaml");
  EXPECT_EQ(p.key, "outer.inner.x");
  EXPECT_EQ(p.value, "7");
  EXPECT_EQ(p.line, 3);
  EXPECT_EQ(p.message(), "t.yaml:3: outer.inner.x = 7: expected a number in [0, 1]");
}

TEST(YamlReader, MissingSectionIsReportedOnceAndItsKeysStayQuiet) {
  YamlReader r = YamlReader::from_text("other: 1\n", "t.yaml");
  const Node sec = r.map(r.root(), "section");
  EXPECT_FALSE(sec.ok);
  r.number(sec, "a", any_finite());
  r.flag(sec, "b");
  r.vec2(sec, "c", any_finite());
  r.check_unknown_keys();
  ASSERT_EQ(r.problem_count(), 2u) << messages(r);
  EXPECT_NE(find_key(r, "section"), nullptr);
  EXPECT_EQ(find_key(r, "section")->expected, "a mapping");
  EXPECT_NE(find_key(r, "other"), nullptr);  // unknown
}

TEST(YamlReader, OptionalGettersUseTheFallbackOnlyWhenAbsent) {
  YamlReader r = YamlReader::from_text("given: 0.5\nbad: 5\nflag: false\nword: b\n", "t.yaml");
  EXPECT_EQ(r.number_or(r.root(), "absent", closed(0.0, 1.0), 0.25), 0.25);
  EXPECT_EQ(r.number_or(r.root(), "given", closed(0.0, 1.0), 0.25), 0.5);
  EXPECT_TRUE(std::isnan(r.number_or(r.root(), "bad", closed(0.0, 1.0), 0.25)));
  EXPECT_EQ(r.integer_or(r.root(), "absent_int", 0, 9, 4), 4);
  EXPECT_EQ(r.flag_or(r.root(), "flag", true), false);
  EXPECT_EQ(r.flag_or(r.root(), "absent_flag", true), true);
  EXPECT_EQ(r.choice_or(r.root(), "word", {"a", "b"}, "a"), "b");
  EXPECT_EQ(r.choice_or(r.root(), "absent_word", {"a", "b"}, "a"), "a");
  EXPECT_FALSE(r.has(r.root(), "absent"));
  EXPECT_TRUE(r.has(r.root(), "given"));
  ASSERT_EQ(r.problem_count(), 1u) << messages(r);
  EXPECT_EQ(r.problems()[0].key, "bad");
  r.check_unknown_keys();
  EXPECT_EQ(r.problem_count(), 1u) << messages(r);  // every present key was asked for
}

TEST(YamlReader, ScalarTypesAreStrict) {
  YamlReader r = YamlReader::from_text(
      "f: 1.5\ni: 3\nplus: +2\nexp: 1e-3\nint_as_float: 2.0\nyes_word: yes\nquoted: \"4\"\nt: True\nempty:\n"
      "hex: 0x10\n",
      "t.yaml");
  const Node root = r.root();
  EXPECT_EQ(r.number(root, "f", any_finite()), 1.5);
  EXPECT_EQ(r.number(root, "i", any_finite()), 3.0);      // an integer is a number
  EXPECT_EQ(r.number(root, "plus", any_finite()), 2.0);
  EXPECT_EQ(r.number(root, "exp", any_finite()), 1e-3);
  EXPECT_EQ(r.integer(root, "i", 0, 10), 3);
  EXPECT_EQ(r.integer(root, "plus", 0, 10), 2);
  EXPECT_TRUE(r.flag(root, "t"));
  r.integer(root, "int_as_float", 0, 10);                 // 2.0 is not an integer
  r.flag(root, "yes_word");                               // YAML 1.2: only true/false
  r.number(root, "quoted", any_finite());                 // a quoted "4" is a string
  r.number(root, "empty", any_finite());                  // present but null
  r.integer(root, "hex", 0, 100);
  ASSERT_EQ(r.problem_count(), 5u) << messages(r);
  EXPECT_EQ(find_key(r, "int_as_float")->expected, "an integer in [0, 10]");
  EXPECT_EQ(find_key(r, "yes_word")->expected, "true or false");
  EXPECT_EQ(find_key(r, "quoted")->value, "\"4\"");
  EXPECT_EQ(find_key(r, "empty")->value, "null");
  EXPECT_EQ(find_key(r, "hex")->value, "0x10");
}

TEST(YamlReader, ListsHaveTheirLengthAndElementsChecked) {
  YamlReader r = YamlReader::from_text("short: [1, 2]\nbad: [1, x, 3]\nnot_list: 4\nup: [1, 3, 2]\n", "t.yaml");
  r.vec3(r.root(), "short", any_finite());
  r.vec3(r.root(), "bad", any_finite());
  r.numbers<2>(r.root(), "not_list", positive());
  const auto up = r.increasing<3>(r.root(), "up", any_finite());
  EXPECT_EQ(up[2], 2.0);
  ASSERT_EQ(r.problem_count(), 4u) << messages(r);
  EXPECT_EQ(find_key(r, "short")->expected, "a list of 3 finite numbers");
  EXPECT_EQ(find_key(r, "bad[1]")->value, "x");
  EXPECT_EQ(find_key(r, "not_list")->expected, "a list of 2 numbers, each > 0");
  EXPECT_EQ(find_key(r, "up[2]")->expected, "a strictly increasing list: a number greater than up[1] = 3");
}

TEST(YamlReader, SymmetricPositiveDefiniteMatrix) {
  YamlReader r = YamlReader::from_text(
      "good: [[2, 1, 0], [1, 2, 0], [0, 0, 1]]\n"
      "asym: [[2, 1, 0], [0, 2, 0], [0, 0, 1]]\n"
      "indef: [[1, 2, 0], [2, 1, 0], [0, 0, 1]]\n"
      "flat: [1, 2, 3]\n",
      "t.yaml");
  const Mat3 good = r.spd_matrix(r.root(), "good", any_finite());
  EXPECT_EQ(good(0, 1), 1.0);
  EXPECT_TRUE(r.spd_matrix(r.root(), "asym", any_finite()).array().isNaN().all());
  r.spd_matrix(r.root(), "indef", any_finite());
  r.spd_matrix(r.root(), "flat", any_finite());
  ASSERT_EQ(r.problem_count(), 3u) << messages(r);
  EXPECT_EQ(find_key(r, "asym")->expected, "a symmetric matrix: element [0][1] = 1 differs from [1][0] = 0");
  EXPECT_EQ(find_key(r, "indef")->expected, "a positive definite matrix (its smallest eigenvalue is -1)");
  EXPECT_NE(find_key(r, "flat")->expected.find("3 lists of 3 numbers"), std::string::npos);
}

TEST(YamlReader, UnknownKeysSuggestTheNearestAcceptedKey) {
  YamlReader r = YamlReader::from_text("sec:\n  mass_kg: 1\n  lenght_m: 2\n  zzz: 3\n", "t.yaml");
  const Node sec = r.map(r.root(), "sec");
  r.number(sec, "mass_kg", any_finite());
  r.number_or(sec, "length_m", any_finite(), 0.0);
  try {
    r.throw_if_problems();
    FAIL() << "expected a Error";
  } catch (const Error& e) {
    ASSERT_EQ(e.problems().size(), 2u) << e.what();
    const Problem* typo = find_key(r, "sec.lenght_m");
    ASSERT_NE(typo, nullptr);
    EXPECT_EQ(typo->line, 3);
    EXPECT_EQ(typo->expected, "a known key of sec, one of: length_m, mass_kg (did you mean length_m?)");
    const Problem* far = find_key(r, "sec.zzz");
    ASSERT_NE(far, nullptr);
    EXPECT_EQ(far->expected, "a known key of sec, one of: length_m, mass_kg");  // nothing near: no guess
  }
}

TEST(YamlReader, UnreadableInputsAreProblemsNotCrashes) {
  YamlReader missing("/nonexistent/dir/file.yaml");
  EXPECT_FALSE(missing.loaded());
  EXPECT_TRUE(std::isnan(missing.number(missing.root(), "x", any_finite())));
  ASSERT_EQ(missing.problem_count(), 1u);  // the getters stay quiet
  EXPECT_EQ(missing.problems()[0].value, "no such file");

  YamlReader syntax = YamlReader::from_text("a: 1\nb: [1, 2\nc: 3\n", "s.yaml");
  EXPECT_FALSE(syntax.loaded());
  ASSERT_EQ(syntax.problem_count(), 1u);
  EXPECT_GT(syntax.problems()[0].line, 0);
  EXPECT_NE(syntax.problems()[0].value.find("YAML syntax error"), std::string::npos);

  YamlReader tabs = YamlReader::from_text("a:\n\t- 1\n", "tab.yaml");
  EXPECT_FALSE(tabs.loaded());
  EXPECT_EQ(tabs.problem_count(), 1u);

  YamlReader scalar = YamlReader::from_text("just a string\n", "x.yaml");
  EXPECT_FALSE(scalar.loaded());
  ASSERT_EQ(scalar.problem_count(), 1u);
  EXPECT_EQ(scalar.problems()[0].value, "the document is just a string");
}

TEST(YamlReader, CrossCheckProblemsAndDeduplication) {
  YamlReader r = YamlReader::from_text("lo: 5\nhi: 1\n", "t.yaml");
  const double lo = r.number(r.root(), "lo", any_finite());
  const double hi = r.number(r.root(), "hi", any_finite());
  if (!(lo < hi)) r.problem(r.root(), "hi", "a number greater than lo (5)");
  if (!(lo < hi)) r.problem(r.root(), "hi", "a number greater than lo (5)");  // the same problem again
  r.problem(r.root(), "absent.key", "something");
  ASSERT_EQ(r.problem_count(), 2u) << messages(r);
  EXPECT_EQ(r.problems()[0].message(), "t.yaml:2: hi = 1: expected a number greater than lo (5)");
  EXPECT_EQ(r.problems()[1].key, "absent.key");
  EXPECT_EQ(r.problems()[1].value, "");
}

// Every loader reads through YamlReader: only regular files up to the size limit, and only UTF-8 text.
TEST(YamlReader, RefusesNonRegularFilesAtOnce) {
  const std::string dir = ::testing::TempDir() + "yaml-reader-" + std::to_string(::getpid());
  std::filesystem::create_directories(dir);
  const std::string fifo = dir + "/fifo.yaml";
  std::filesystem::remove(fifo);
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  for (const std::string& path : {fifo, std::string("/dev/zero"), dir}) {
    YamlReader r(path);  // returns at once: no blocking open, no endless read
    EXPECT_FALSE(r.loaded()) << path;
    ASSERT_EQ(r.problem_count(), 1u) << path;
    EXPECT_EQ(r.problems()[0].file, path);
    EXPECT_EQ(r.problems()[0].expected, "a regular YAML file") << r.problems()[0].message();
  }
  std::filesystem::remove_all(dir);
}

TEST(YamlReader, RefusesAFileOverTheSizeLimit) {
  const std::string path = ::testing::TempDir() + "big-" + std::to_string(::getpid()) + ".yaml";
  {
    std::ofstream out(path);
    out << "a: 1\n";
    for (int i = 0; i < 1100; ++i) out << "# " << std::string(1000, 'x') << "\n";  // > 1 MiB of comments
  }
  YamlReader r(path);
  EXPECT_FALSE(r.loaded());
  ASSERT_EQ(r.problem_count(), 1u);
  EXPECT_EQ(r.problems()[0].expected, "a YAML file of at most 1048576 bytes (1 MiB)") << r.problems()[0].message();
  std::filesystem::remove(path);
}

TEST(YamlReader, RefusesTextThatIsNotUtf8) {
  YamlReader r = YamlReader::from_text("a: 1\nname: caf\xe9\n", "latin1.yaml");
  EXPECT_FALSE(r.loaded());
  ASSERT_EQ(r.problem_count(), 1u);
  EXPECT_EQ(r.problems()[0].message(),
            "latin1.yaml: byte 0xe9 at line 2, column 10 is not valid UTF-8: expected a file of UTF-8 text");
  YamlReader ok = YamlReader::from_text("name: caf\xc3\xa9\n", "utf8.yaml");
  EXPECT_TRUE(ok.loaded());
  EXPECT_EQ(ok.text(ok.root(), "name"), "caf\xc3\xa9");
}

}  // namespace
}  // namespace softankle::config
