#include "renderer/category_map.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"

namespace dmask {

extern const char kDefaultCategoryMapTsv[];  // Generated from the .tsv.

const std::vector<std::string>& Pix3dCategories() {
  static const auto* const kCategories = new std::vector<std::string>{
      "bed", "bookcase", "chair", "desk", "misc", "sofa", "table", "tool", "wardrobe"};
  return *kCategories;
}

bool IsPix3dCategory(const std::string& name) {
  const auto& categories = Pix3dCategories();
  return std::find(categories.begin(), categories.end(), name) != categories.end();
}

absl::StatusOr<CategoryMap> CategoryMap::Parse(const std::string& text, const std::string& source) {
  CategoryMap map;
  int line_number = 0;
  for (absl::string_view line : absl::StrSplit(text, '\n')) {
    ++line_number;
    line = absl::StripTrailingAsciiWhitespace(line);
    if (line.empty() || line[0] == '#') continue;
    const std::vector<std::string> columns = absl::StrSplit(line, '\t');
    const std::string where = absl::StrCat(source, ":", line_number);
    if (columns.size() != 3) {
      return absl::InvalidArgumentError(
          absl::StrCat(where, ": expected 3 tab-separated columns (category, field, pattern), got ",
                       columns.size()));
    }
    Rule rule;
    if (columns[0] != "-") {
      if (!IsPix3dCategory(columns[0])) {
        return absl::InvalidArgumentError(
            absl::StrCat(where, ": unknown category '", columns[0],
                         "'; valid: ", absl::StrJoin(Pix3dCategories(), ", "), ", -"));
      }
      rule.category = columns[0];
    }
    if (columns[1] == "name") {
      rule.field = Rule::Field::kName;
    } else if (columns[1] == "tags") {
      rule.field = Rule::Field::kTags;
    } else if (columns[1] == "catalog") {
      rule.field = Rule::Field::kCatalog;
    } else if (columns[1] == "any") {
      rule.field = Rule::Field::kAny;
    } else {
      return absl::InvalidArgumentError(absl::StrCat(where, ": unknown field '", columns[1],
                                                     "'; valid: name, tags, catalog, any"));
    }
    try {
      rule.pattern =
          std::regex(columns[2], std::regex::ECMAScript | std::regex::icase | std::regex::optimize);
    } catch (const std::regex_error& error) {
      return absl::InvalidArgumentError(
          absl::StrCat(where, ": bad pattern '", columns[2], "': ", error.what()));
    }
    map.rules_.push_back(std::move(rule));
  }
  return map;
}

const CategoryMap& CategoryMap::Default() {
  static const CategoryMap* const kDefault = [] {
    auto parsed = Parse(kDefaultCategoryMapTsv, "renderer/data/pix3d_categories.tsv");
    if (!parsed.ok()) std::abort();  // The build embeds a tested table.
    return new CategoryMap(std::move(parsed).value());
  }();
  return *kDefault;
}

std::optional<std::string> CategoryMap::Classify(const CatalogFields& fields) const {
  for (const Rule& rule : rules_) {
    bool matched = false;
    switch (rule.field) {
      case Rule::Field::kName:
        matched = std::regex_search(fields.name, rule.pattern);
        break;
      case Rule::Field::kTags:
        matched = std::regex_search(fields.tags, rule.pattern);
        break;
      case Rule::Field::kCatalog:
        matched = std::regex_search(fields.catalog_category, rule.pattern);
        break;
      case Rule::Field::kAny:
        matched = std::regex_search(fields.name, rule.pattern) ||
                  std::regex_search(fields.tags, rule.pattern) ||
                  std::regex_search(fields.catalog_category, rule.pattern);
        break;
    }
    if (!matched) continue;
    if (rule.category.empty()) return std::nullopt;
    return rule.category;
  }
  return std::nullopt;
}

}  // namespace dmask
