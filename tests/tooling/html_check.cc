#include "tests/tooling/html_check.h"

#include <algorithm>
#include <cctype>
#include <set>

namespace visa::testing {
namespace {

const std::set<std::string> kVoid = {"area",  "base", "br",   "col",    "embed", "hr", "img",
                                     "input", "link", "meta", "source", "track", "wbr"};

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

}  // namespace

HtmlCheck CheckHtml(const std::string& html) {
  HtmlCheck out;
  std::vector<std::string> stack;
  size_t i = 0;
  auto fail = [&out](size_t at, const std::string& why) {
    out.error = "at byte " + std::to_string(at) + ": " + why;
    return out;
  };
  while (i < html.size()) {
    if (html[i] != '<') {
      if (html[i] == '>') return fail(i, "stray '>'");
      ++i;
      continue;
    }
    size_t end = html.find('>', i);
    if (end == std::string::npos) return fail(i, "unclosed tag");
    std::string tag = html.substr(i + 1, end - i - 1);
    size_t at = i;
    i = end + 1;
    if (tag.rfind("!DOCTYPE", 0) == 0 || tag.rfind("!doctype", 0) == 0) continue;
    if (tag.rfind("!--", 0) == 0) continue;
    bool closing = !tag.empty() && tag[0] == '/';
    std::string body = closing ? tag.substr(1) : tag;
    size_t name_end = 0;
    while (name_end < body.size() && (std::isalnum(static_cast<unsigned char>(body[name_end])))) {
      ++name_end;
    }
    std::string name = Lower(body.substr(0, name_end));
    if (name.empty()) return fail(at, "tag without a name");
    if (closing) {
      if (stack.empty() || stack.back() != name) {
        return fail(at, "</" + name + "> closes " + (stack.empty() ? "nothing" : stack.back()));
      }
      stack.pop_back();
      continue;
    }
    // Attributes: name="value" pairs, quotes balanced.
    std::string attrs = body.substr(name_end);
    if (std::count(attrs.begin(), attrs.end(), '"') % 2 != 0) {
      return fail(at, "unbalanced quotes in <" + name + ">");
    }
    if (name == "img") {
      size_t p = attrs.find("src=\"");
      if (p == std::string::npos) return fail(at, "<img> without src");
      size_t q = attrs.find('"', p + 5);
      out.img_srcs.push_back(attrs.substr(p + 5, q - p - 5));
    }
    bool self_closed = !attrs.empty() && attrs.back() == '/';
    if (!kVoid.count(name) && !self_closed) stack.push_back(name);
    if (name == "script" || name == "style") {
      size_t close = html.find("</" + name, i);
      if (close == std::string::npos) return fail(at, "<" + name + "> never closed");
      i = close;
    }
  }
  if (!stack.empty()) return fail(html.size(), "<" + stack.back() + "> never closed");
  out.well_formed = true;
  return out;
}

}  // namespace visa::testing
