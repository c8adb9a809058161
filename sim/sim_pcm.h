#pragma once
// The simulated head rig's audio interface behind the ALSA capture seam (PcmSource), so that a
// simulated take's microphones run through the ALSA backend's capture path (PcmCapture's
// timing and overrun accounting, the microphones device, its re-open) as a real interface's do.
//
// It lies the way a USB audio interface does: its sample clock free-runs against true time
// (RigLies::audio_drift_ppm) with a phase of its own; each read's hardware timestamp is latched
// late by up to RigLies::audio_jitter_ms, now and then by much more (the studio's late
// outliers), never early; during a scripted dropout the transfers are lost, and the capture
// finds an overrun when they come back. Two channels: main and backup, S24_3LE.

#include <memory>

#include "duet/drivers/alsa_pcm.h"
#include "sim/sim.h"

namespace duet::sim {

// Opens actor `actor_index`'s interface (PcmConfig::open_source): the PCM's period and rate are
// the config's, its channels two. Each open starts the interface's sample count afresh and
// publishes its clock to the world (SimWorld::AudioClockOf).
PcmSourceOpener SimPcmOpener(std::shared_ptr<const SimWorld> world, RigLies lies, int actor_index);

}  // namespace duet::sim
