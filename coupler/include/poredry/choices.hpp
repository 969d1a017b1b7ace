#pragma once
// Named choices of a config key (solver mode, boundary-layer model, entry radius): one table
// per choice holds the names, so that parsing, messages and output cannot disagree.
#include <array>
#include <cstddef>
#include <string>

#include <fmt/format.h>

#include "poredry/error.hpp"

namespace poredry {

template <class E>
struct Choice {
  E value;
  const char* name;
};

// "a", "b" or "c": the names of a table, for messages.
template <class E, std::size_t N>
std::string choice_names(const std::array<Choice<E>, N>& table) {
  std::string out;
  for (std::size_t i = 0; i < N; ++i)
    out += fmt::format("{}\"{}\"", i == 0 ? "" : i + 1 == N ? " or " : ", ", table[i].name);
  return out;
}

// The entry named `name`, or nullptr.
template <class E, std::size_t N>
const Choice<E>* find_choice(const std::array<Choice<E>, N>& table, const std::string& name) {
  for (const auto& c : table)
    if (name == c.name) return &c;
  return nullptr;
}

// The value named `name`; unknown: an Error "WHAT "name": use "a", "b" or "c"".
template <class E, std::size_t N>
E parse_choice(const std::array<Choice<E>, N>& table, const std::string& name, const std::string& what) {
  if (const auto* c = find_choice(table, name)) return c->value;
  throw Error(fmt::format("{} \"{}\" is unknown: use {}", what, name, choice_names(table)));
}

template <class E, std::size_t N>
const char* choice_name(const std::array<Choice<E>, N>& table, E value) {
  for (const auto& c : table)
    if (c.value == value) return c.name;
  return "?";
}

}  // namespace poredry
