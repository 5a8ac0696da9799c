//! Training the learned scene generator (`learned`, the paper's LCTGen) on the real logs:
//! LCTGen's losses, the training loop and the `safefusion generator` commands. The network,
//! its windows, checkpoints and decoder are `operators/learned`'s, so `collisiongen` decodes
//! with a checkpoint without linking this loop.

pub mod cli;
pub mod loss;
pub mod train;
