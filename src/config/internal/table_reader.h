// The config layer's TOML table reader (private): typed getters that report a wrong type
// or value at the key's own file:line:column, and every key not read as unknown.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <set>
#include <string>
#include <vector>

#include <toml++/toml.h>

#include "rackdet/config/config.h"

namespace rackdet::config_internal {

/// Reads one TOML table, remembering which keys were consumed so that every other key is
/// reported as unknown, at its own line and column.
class TableReader {
 public:
  /// `name`: the table's qualified name ("" for the root); the keys read that are present
  /// are added to *keys_set, qualified, when it is not null, and their values' positions
  /// to *places (see ConfigOrigin::places) when that is not null.
  TableReader(const toml::table& table, std::string name, const std::string& source,
              std::set<std::string>* keys_set,
              std::map<std::string, SourcePlace>* places = nullptr)
      : table_(table), name_(std::move(name)), source_(source), keys_set_(keys_set),
        places_(places) {}

  /// A reader of the sub-table `key` of this one.
  TableReader Sub(const toml::table& table, const std::string& key) const {
    return TableReader(table, Qualified(key), source_, keys_set_, places_);
  }

  [[noreturn]] void FailAt(const toml::source_region& where, const std::string& reason) const {
    throw ConfigError(source_, static_cast<int>(where.begin.line), static_cast<int>(where.begin.column), reason);
  }

  const toml::node* Take(const std::string& key) {
    known_.insert(key);
    const toml::node* n = table_.get(key);
    if (n && keys_set_) keys_set_->insert(Qualified(key));
    if (n) Place(Qualified(key), *n);
    return n;
  }

  /// Remembers where `node`, the value of `qualified`, is.
  void Place(const std::string& qualified, const toml::node& node) const {
    if (!places_) return;
    const toml::source_position& at = node.source().begin;
    (*places_)[qualified] = SourcePlace{static_cast<int>(at.line), static_cast<int>(at.column)};
  }

  std::string Qualified(const std::string& key) const { return name_.empty() ? key : name_ + "." + key; }

  void String(const std::string& key, std::string* out) {
    if (const toml::node* n = Take(key)) {
      const auto* s = n->as_string();
      if (!s) FailAt(n->source(), Qualified(key) + ": expected a string");
      *out = s->get();
    }
  }

  /// A float; an integer is accepted too. `check` returns an empty string or the reason.
  void Double(const std::string& key, double* out, const std::function<std::string(double)>& check = {}) {
    if (const toml::node* n = Take(key)) {
      double v = 0.0;
      if (const auto* f = n->as_floating_point()) v = f->get();
      else if (const auto* i = n->as_integer()) v = static_cast<double>(i->get());
      else FailAt(n->source(), Qualified(key) + ": expected a number");
      if (!std::isfinite(v)) FailAt(n->source(), Qualified(key) + ": must be finite");
      if (check) {
        if (const std::string why = check(v); !why.empty()) FailAt(n->source(), Qualified(key) + ": " + why);
      }
      *out = v;
    }
  }

  void Int(const std::string& key, int* out, std::int64_t lo, std::int64_t hi) {
    if (const toml::node* n = Take(key)) {
      const auto* i = n->as_integer();
      if (!i) FailAt(n->source(), Qualified(key) + ": expected an integer");
      if (i->get() < lo || i->get() > hi) {
        FailAt(n->source(), Qualified(key) + ": must be in [" + std::to_string(lo) + ", " + std::to_string(hi) +
                                "], got " + std::to_string(i->get()));
      }
      *out = static_cast<int>(i->get());
    }
  }

  void Bool(const std::string& key, bool* out) {
    if (const toml::node* n = Take(key)) {
      const auto* b = n->as_boolean();
      if (!b) FailAt(n->source(), Qualified(key) + ": expected true or false");
      *out = b->get();
    }
  }

  /// An array of rack names, checked by CheckRackNames (the CLI's --racks is too).
  void RackNames(const std::string& key, std::vector<std::string>* out) {
    if (const toml::node* n = Take(key)) {
      const auto* arr = n->as_array();
      if (!arr) FailAt(n->source(), Qualified(key) + ": expected an array of strings");
      std::vector<std::string> values;
      for (const toml::node& el : *arr) {
        const auto* s = el.as_string();
        if (!s) FailAt(el.source(), Qualified(key) + ": expected an array of strings");
        Place(Qualified(key) + "[" + std::to_string(values.size()) + "]", el);
        values.push_back(s->get());
      }
      std::size_t bad = 0;
      if (const std::string why = CheckRackNames(values, &bad); !why.empty()) {
        FailAt((*arr)[bad].source(), Qualified(key) + ": " + why);
      }
      *out = std::move(values);
    }
  }

  /// A sub-table, or nullptr if absent; a non-table value there is an error.
  const toml::table* Table(const std::string& key) {
    const toml::node* n = Take(key);
    if (!n) return nullptr;
    const auto* t = n->as_table();
    if (!t) FailAt(n->source(), Qualified(key) + ": expected a table [" + Qualified(key) + "]");
    return t;
  }

  const toml::node* Raw(const std::string& key) { return Take(key); }

  /// Every key not consumed is an error at its own position.
  void RejectUnknown() const {
    for (auto&& [k, v] : table_) {
      const std::string key(k.str());
      if (!known_.count(key)) FailAt(k.source(), "unknown key '" + Qualified(key) + "'");
    }
  }

 private:
  const toml::table& table_;
  std::string name_;
  const std::string& source_;
  std::set<std::string>* keys_set_;
  std::map<std::string, SourcePlace>* places_;
  std::set<std::string> known_;
};

}  // namespace rackdet::config_internal
