#include "daemon/bundle/stream_sink.h"

#include "duet/base/status_macros.h"

namespace duet {

absl::StatusOr<std::unique_ptr<McapSink>> McapSink::Open(const std::string& path, std::shared_ptr<WriteBudget> budget,
                                                         Options options) {
  std::unique_ptr<McapSink> sink(new McapSink());
  DUET_ASSIGN_OR_RETURN(auto file, WritableFile::Create(path, std::move(budget), /*direct=*/true));
  mcap::WriterOptions wo{"", "duet"};
  wo.compression = options.compression;
  wo.zstd_level = options.zstd_level;
  DUET_ASSIGN_OR_RETURN(sink->mcap_, mcap::Writer::Open(std::move(file), wo));
  DUET_ASSIGN_OR_RETURN(const uint16_t schema,
                        sink->mcap_->AddSchema(std::move(options.schema_name), "protobuf", std::move(options.schema_data)));
  DUET_ASSIGN_OR_RETURN(sink->channel_, sink->mcap_->AddChannel(schema, std::move(options.topic), "protobuf",
                                                                std::move(options.metadata)));
  return sink;
}

absl::Status McapSink::Write(uint64_t log_time, uint64_t publish_time, std::initializer_list<std::string_view> parts) {
  ++written_;
  return mcap_->WriteParts(channel_, static_cast<uint32_t>(written_ - 1), log_time, publish_time, parts);
}

absl::Status McapSink::CloseChunk() {
  DUET_RETURN_IF_ERROR(mcap_->FlushChunk());
  in_closed_chunks_ = written_;
  return absl::OkStatus();
}

absl::Status McapSink::Flush() {
  if (!mcap_) return absl::OkStatus();
  DUET_RETURN_IF_ERROR(mcap_->Sync());
  durable_ = in_closed_chunks_;
  return absl::OkStatus();
}

absl::Status McapSink::Close() {
  if (!mcap_) return absl::OkStatus();
  absl::Status s = mcap_->Close();
  if (s.ok()) {
    sha256_ = mcap_->sha256();
    durable_ = written_;
  }
  stored_bytes_ = static_cast<int64_t>(mcap_->stored_bytes());
  mcap_.reset();
  return s;
}

void McapSink::Salvage() {
  // A failed close leaves the file linearly readable up to its last complete chunk.
  if (mcap_) (void)mcap_->Close();
  mcap_.reset();
}

absl::StatusOr<std::unique_ptr<BwfSink>> BwfSink::Open(const std::string& path, const BwfInfo& info,
                                                       std::shared_ptr<WriteBudget> budget) {
  std::unique_ptr<BwfSink> sink(new BwfSink());
  sink->path_ = path;
  DUET_ASSIGN_OR_RETURN(sink->bwf_, BwfWriter::Create(path, info, std::move(budget)));
  return sink;
}

void BwfSink::Salvage() {
  (void)bwf_->Close();
  (void)RepairWavHeader(path_);
}

}  // namespace duet
