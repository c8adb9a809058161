#include "daemon/bundle/mcap_parse.h"

namespace duet::mcap {

bool ParseSchema(std::string_view body, Schema* sc) {
  Cursor c(body);
  std::string_view data;
  if (!c.U16(&sc->id) || !c.Str(&sc->name) || !c.Str(&sc->encoding) || !c.Bytes32(&data)) {
    return false;
  }
  sc->data.assign(data);
  return true;
}

bool ParseChannel(std::string_view body, Channel* ch) {
  Cursor c(body);
  std::string_view map;
  if (!c.U16(&ch->id) || !c.U16(&ch->schema_id) || !c.Str(&ch->topic) ||
      !c.Str(&ch->message_encoding) || !c.Bytes32(&map)) {
    return false;
  }
  Cursor m(map);
  while (m.left() > 0) {
    std::string k, v;
    if (!m.Str(&k) || !m.Str(&v)) return false;
    ch->metadata[k] = v;
  }
  return true;
}

bool ParseMessage(std::string_view body, Message* msg) {
  Cursor c(body);
  if (!c.U16(&msg->channel_id) || !c.U32(&msg->sequence) || !c.U64(&msg->log_time) ||
      !c.U64(&msg->publish_time)) {
    return false;
  }
  msg->data = c.Rest();
  return true;
}

bool ParseChunkHead(std::string_view body, ChunkHead* head) {
  Cursor c(body);
  return c.U64(&head->message_start_time) && c.U64(&head->message_end_time) && c.U64(&head->uncompressed_size) &&
         c.U32(&head->uncompressed_crc) && c.Str(&head->compression) && c.Bytes64(&head->records);
}

}  // namespace duet::mcap
