#pragma once

// Assigns Pix3D categories to catalog entries by the rules of a table kept as
// data (renderer/data/pix3d_categories.tsv, built into the binary; a user
// table replaces it). Thread safe once built.

#include <optional>
#include <regex>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace dmask {

// Pix3D's categories, in its order.
const std::vector<std::string>& Pix3dCategories();
bool IsPix3dCategory(const std::string& name);

struct CatalogFields {
  std::string name;
  std::string tags;              // comma separated, as in the catalog
  std::string catalog_category;  // SweetHome3D's own category
};

class CategoryMap {
 public:
  // Parses a table; errors name `source` and the line.
  static absl::StatusOr<CategoryMap> Parse(const std::string& text, const std::string& source);
  // The built-in table.
  static const CategoryMap& Default();

  // The Pix3D category, or nullopt when the entry is left out.
  std::optional<std::string> Classify(const CatalogFields& fields) const;

 private:
  struct Rule {
    std::string category;  // empty: leave out
    enum class Field { kName, kTags, kCatalog, kAny } field;
    std::regex pattern;
  };
  std::vector<Rule> rules_;
};

}  // namespace dmask
