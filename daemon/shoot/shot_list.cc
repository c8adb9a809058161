#include "daemon/shoot/shot_list.h"

#include <cctype>
#include <cmath>
#include <set>

#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "nlohmann/json.hpp"

namespace duet {
namespace {

constexpr const char* kRequired[] = {"id", "relationship", "emotion", "character_setup", "scenario"};

struct Field {
  std::string text;
  int line;  // where the field begins (1-based)
};

struct Row {
  std::vector<Field> fields;
  int line;  // where the row begins
};

// RFC 4180 rows; INVALID_ARGUMENT for a quote left open or a stray quote inside a bare field.
absl::StatusOr<std::vector<Row>> SplitCsv(const std::string& text, const std::string& name) {
  std::vector<Row> rows;
  size_t i = 0;
  if (text.compare(0, 3, "\xEF\xBB\xBF") == 0) i = 3;
  int line = 1;
  Row row{{}, line};
  Field field{"", line};
  bool quoted = false, was_quoted = false, any = false;
  auto end_field = [&] {
    row.fields.push_back(std::move(field));
    field = Field{"", line};
    was_quoted = false;
  };
  auto end_row = [&] {
    end_field();
    // A line with nothing on it (a trailing newline, a blank line) is no row.
    if (!(row.fields.size() == 1 && row.fields[0].text.empty() && !any)) rows.push_back(std::move(row));
    row = Row{{}, line};
    field.line = line;
    any = false;
  };
  for (; i < text.size(); ++i) {
    const char c = text[i];
    if (quoted) {
      if (c == '"') {
        if (i + 1 < text.size() && text[i + 1] == '"') {
          field.text += '"';
          ++i;
        } else {
          quoted = false;
        }
      } else {
        if (c == '\n') ++line;
        field.text += c;
      }
      continue;
    }
    switch (c) {
      case '"':
        if (!field.text.empty() || was_quoted) {
          return absl::InvalidArgumentError(absl::StrCat(name, " line ", line, ", column ", row.fields.size() + 1,
                                                         ": a quote inside an unquoted field (quote the whole field)"));
        }
        quoted = was_quoted = any = true;
        break;
      case ',':
        any = true;
        end_field();
        break;
      case '\r':
        break;
      case '\n':
        ++line;
        end_row();
        break;
      default:
        if (was_quoted) {
          return absl::InvalidArgumentError(absl::StrCat(name, " line ", line, ", column ", row.fields.size() + 1,
                                                         ": text after a closing quote"));
        }
        any = true;
        field.text += c;
    }
  }
  if (quoted) {
    return absl::InvalidArgumentError(absl::StrCat(name, " line ", field.line, ", column ", row.fields.size() + 1,
                                                   ": a quoted field is never closed"));
  }
  end_row();
  return rows;
}

std::string Trim(const std::string& s) { return std::string(absl::StripAsciiWhitespace(s)); }

std::vector<std::string> SplitActors(const std::string& s) {
  std::vector<std::string> out;
  for (absl::string_view a : absl::StrSplit(s, ';', absl::SkipWhitespace())) {
    out.push_back(std::string(absl::StripAsciiWhitespace(a)));
  }
  return out;
}

// Checks one shot's fields; `where(key)` names the field in an error.
template <typename Where>
absl::Status CheckShot(const Shot& s, std::set<std::string>& ids, Where where) {
  if (absl::Status st = ValidateShotId(s.id); !st.ok()) return absl::InvalidArgumentError(absl::StrCat(where("id"), ": ", st.message()));
  if (!ids.insert(s.id).second) {
    return absl::InvalidArgumentError(absl::StrCat(where("id"), ": duplicate shot id '", s.id, "'"));
  }
  const std::pair<const char*, const std::string*> required[] = {
      {"relationship", &s.relationship}, {"emotion", &s.emotion}, {"character_setup", &s.character_setup}, {"scenario", &s.scenario}};
  for (const auto& [key, value] : required) {
    if (value->empty()) return absl::InvalidArgumentError(absl::StrCat(where(key), ": empty (it is required)"));
  }
  for (const std::string& a : s.actors) {
    if (absl::Status st = ValidateShotId(a); !st.ok()) {
      return absl::InvalidArgumentError(absl::StrCat(where("actors"), ": actor '", a, "' is no safe name"));
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<double> PlannedSeconds(const std::string& text) {
  double v = 0;
  if (!absl::SimpleAtod(text, &v) || !std::isfinite(v) || v <= 0 || v > 86400) {
    return absl::InvalidArgumentError(absl::StrCat("planned_s '", text, "' is no number of seconds in (0, 86400]"));
  }
  return v;
}

}  // namespace

std::map<std::string, std::string> Shot::ScenarioKeys() const {
  std::map<std::string, std::string> keys = extra;
  keys["relationship"] = relationship;
  keys["emotion"] = emotion;
  keys["character_setup"] = character_setup;
  keys["scenario"] = scenario;
  if (!actors.empty()) keys["actors"] = absl::StrJoin(actors, ";");
  return keys;
}

absl::Status ValidateShotId(const std::string& id) {
  if (id.empty()) return absl::InvalidArgumentError("the shot id is empty");
  if (id.size() > 64) return absl::InvalidArgumentError(absl::StrCat("shot id '", id.substr(0, 64), "...' is longer than 64 bytes"));
  if (id[0] == '.') return absl::InvalidArgumentError(absl::StrCat("shot id '", id, "' starts with '.'"));
  for (char c : id) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.')) {
      return absl::InvalidArgumentError(absl::StrCat("shot id '", id, "' holds '", std::string(1, c),
                                                     "': use letters, digits, '_', '-' or '.'"));
    }
  }
  if (id.find("..") != std::string::npos) return absl::InvalidArgumentError(absl::StrCat("shot id '", id, "' contains '..'"));
  return absl::OkStatus();
}

absl::Status ValidateScenarioKey(const std::string& key) {
  if (key.empty() || key.size() > 64 || !(key[0] >= 'a' && key[0] <= 'z')) {
    return absl::InvalidArgumentError(absl::StrCat("column '", key, "': a key is 1-64 of a-z, 0-9, '_', starting with a letter"));
  }
  for (char c : key) {
    if (!((c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_')) {
      return absl::InvalidArgumentError(absl::StrCat("column '", key, "': a key is 1-64 of a-z, 0-9, '_', starting with a letter"));
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<std::vector<Shot>> ParseShotCsv(const std::string& text, const std::string& name) {
  auto rows = SplitCsv(text, name);
  if (!rows.ok()) return rows.status();
  if (rows->empty()) return absl::InvalidArgumentError(absl::StrCat(name, ": empty (a header row is needed)"));
  const Row& header = rows->front();
  std::vector<std::string> columns;
  std::set<std::string> seen;
  for (size_t c = 0; c < header.fields.size(); ++c) {
    std::string col = absl::AsciiStrToLower(Trim(header.fields[c].text));
    const std::string at = absl::StrCat(name, " line ", header.line, ", column ", c + 1);
    if (absl::Status st = ValidateScenarioKey(col); !st.ok()) return absl::InvalidArgumentError(absl::StrCat(at, ": ", st.message()));
    if (!seen.insert(col).second) return absl::InvalidArgumentError(absl::StrCat(at, ": column '", col, "' is given twice"));
    columns.push_back(std::move(col));
  }
  for (const char* r : kRequired) {
    if (!seen.count(r)) {
      return absl::InvalidArgumentError(absl::StrCat(name, " line ", header.line, ": no '", r, "' column (the header has ",
                                                     absl::StrJoin(columns, ", "), ")"));
    }
  }
  std::vector<Shot> shots;
  std::set<std::string> ids;
  for (size_t r = 1; r < rows->size(); ++r) {
    const Row& row = (*rows)[r];
    if (row.fields.size() != columns.size()) {
      return absl::InvalidArgumentError(absl::StrCat(name, " line ", row.line, ": ", row.fields.size(), " fields, the header has ",
                                                     columns.size()));
    }
    Shot s;
    for (size_t c = 0; c < columns.size(); ++c) {
      const std::string& col = columns[c];
      std::string v = Trim(row.fields[c].text);
      if (col == "id") s.id = v;
      else if (col == "relationship") s.relationship = v;
      else if (col == "emotion") s.emotion = v;
      else if (col == "character_setup") s.character_setup = v;
      else if (col == "scenario") s.scenario = v;
      else if (col == "actors") s.actors = SplitActors(v);
      else if (col == "planned_s") {
        if (!v.empty()) {
          auto p = PlannedSeconds(v);
          if (!p.ok()) {
            return absl::InvalidArgumentError(
                absl::StrCat(name, " line ", row.fields[c].line, ", column ", c + 1, " (planned_s): ", p.status().message()));
          }
          s.planned_s = *p;
        }
      } else if (!v.empty()) {
        s.extra[col] = v;
      }
    }
    auto where = [&](const std::string& key) {
      size_t c = 0;
      while (c < columns.size() && columns[c] != key) ++c;
      const int line = c < row.fields.size() ? row.fields[c].line : row.line;
      return absl::StrCat(name, " line ", line, ", column ", c + 1, " (", key, ")");
    };
    if (absl::Status st = CheckShot(s, ids, where); !st.ok()) return st;
    shots.push_back(std::move(s));
  }
  return shots;
}

absl::StatusOr<std::vector<Shot>> ParseShotJson(const std::string& text, const std::string& name) {
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(name, ": not JSON: ", e.what()));
  }
  if (doc.is_object() && doc.contains("shots")) doc = doc["shots"];
  if (!doc.is_array()) return absl::InvalidArgumentError(absl::StrCat(name, ": wants an array of shots (or {\"shots\": [...]})"));
  std::vector<Shot> shots;
  std::set<std::string> ids;
  for (size_t i = 0; i < doc.size(); ++i) {
    const nlohmann::json& e = doc[i];
    auto where = [&](const std::string& key) { return absl::StrCat(name, " entry ", i + 1, " (", key, ")"); };
    if (!e.is_object()) return absl::InvalidArgumentError(absl::StrCat(name, " entry ", i + 1, ": not an object"));
    Shot s;
    for (const auto& [key, value] : e.items()) {
      if (absl::Status st = ValidateScenarioKey(key); !st.ok()) return absl::InvalidArgumentError(absl::StrCat(where(key), ": ", st.message()));
      if (key == "planned_s") {
        if (value.is_null()) continue;
        if (!value.is_number() || !(value.get<double>() > 0) || value.get<double>() > 86400) {
          return absl::InvalidArgumentError(absl::StrCat(where(key), ": not a number of seconds in (0, 86400]"));
        }
        s.planned_s = value.get<double>();
        continue;
      }
      if (key == "actors") {
        if (value.is_array()) {
          for (const auto& a : value) {
            if (!a.is_string()) return absl::InvalidArgumentError(absl::StrCat(where(key), ": actors are strings"));
            s.actors.push_back(Trim(a.get<std::string>()));
          }
        } else if (value.is_string()) {
          s.actors = SplitActors(value.get<std::string>());
        } else {
          return absl::InvalidArgumentError(absl::StrCat(where(key), ": an array of names or a ';'-separated string"));
        }
        continue;
      }
      std::string v;
      if (value.is_string()) v = Trim(value.get<std::string>());
      else if (value.is_number() || value.is_boolean()) v = value.dump();
      else if (!value.is_null()) return absl::InvalidArgumentError(absl::StrCat(where(key), ": a string, a number or a boolean"));
      if (key == "id") s.id = v;
      else if (key == "relationship") s.relationship = v;
      else if (key == "emotion") s.emotion = v;
      else if (key == "character_setup") s.character_setup = v;
      else if (key == "scenario") s.scenario = v;
      else if (!v.empty()) s.extra[key] = v;
    }
    if (absl::Status st = CheckShot(s, ids, where); !st.ok()) return st;
    shots.push_back(std::move(s));
  }
  return shots;
}

absl::StatusOr<std::vector<Shot>> ParseShotList(const std::string& text, const std::string& name) {
  for (char c : text) {
    if (std::isspace(static_cast<unsigned char>(c))) continue;
    if (c == '[' || c == '{') return ParseShotJson(text, name);
    break;
  }
  return ParseShotCsv(text, name);
}

}  // namespace duet
