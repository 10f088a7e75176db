pub use swarmtrack_core as core;
