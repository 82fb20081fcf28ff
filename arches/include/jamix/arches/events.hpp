#pragma once
// Jam / unjam / valve events and their JSON-lines form (events.jsonl): one
// JSON object per line with keys `t` [tau], `event` ("jam" | "unjam" |
// "valve_open" | "valve_close"), `orifice` (counted from 1) and event-specific
// keys (jam_monitor.hpp lists them).
//
// Lines are written in the order events are DETECTED. A jam is dated back to
// the last exit before it (see jam_monitor.hpp), so a file need not be sorted
// by `t`; readers that need time order sort (read_events_jsonl keeps file
// order, sort_events sorts stably by t).
#include <iosfwd>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace jamix::arches {

enum class EventKind { Jam, Unjam, ValveOpen, ValveClose };

/// "jam", "unjam", "valve_open", "valve_close".
const char* to_string(EventKind kind);
/// Inverse of to_string; throws InputError naming the value and the allowed names.
EventKind parse_event_kind(const std::string& name);

struct Event {
  double t = 0.0;                                 ///< [tau]
  EventKind kind = EventKind::Jam;
  int orifice = 1;                                ///< counted from 1
  nlohmann::json extra = nlohmann::json::object();  ///< further keys (never t, event, orifice)
};

/// The event as one JSON object (extra keys merged in).
nlohmann::json to_json(const Event& event);
/// Parses one object; throws InputError naming `where`, the key and the value.
Event event_from_json(const nlohmann::json& object, const std::string& where);

/// Writes one line (compact JSON + '\n').
void write_event_line(std::ostream& out, const Event& event);

/// Reads every non-blank line; throws InputError "<source>:<line>: ..." on
/// malformed JSON, a missing key, a non-finite t or an orifice < 1.
std::vector<Event> read_events_jsonl(std::istream& in, const std::string& source = "events.jsonl");
std::vector<Event> read_events_file(const std::string& path);

/// Stable sort by t (detection order kept among equal times).
void sort_events(std::vector<Event>& events);

}  // namespace jamix::arches
