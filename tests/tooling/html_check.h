// A strict-enough well-formedness check for the HTML pages the project writes (the gallery):
// every non-void element closed in order, attributes quoted, and the list of local files the
// page references (img src), so tests can check that each exists and decodes.
//
// Thread safety: pure function.
#ifndef VISA_TESTS_TOOLING_HTML_CHECK_H_
#define VISA_TESTS_TOOLING_HTML_CHECK_H_

#include <string>
#include <vector>

namespace visa::testing {

struct HtmlCheck {
  bool well_formed = false;
  std::string error;                  // the first problem found, with its byte offset
  std::vector<std::string> img_srcs;  // every <img src="..."> in order
};

HtmlCheck CheckHtml(const std::string& html);

}  // namespace visa::testing

#endif  // VISA_TESTS_TOOLING_HTML_CHECK_H_
