//! The equations of the channel sets a filter meets: a channel dropped (NaN, past its range),
//! rejected by screening or isolated leaves a set of used channels whose Gram factors and
//! per-sample maps are formed once and kept in a small cache of fixed capacity inside the
//! filter, so that a sample of a known set costs a pass over its channels (two when the set has
//! more equations than quadratic terms it determines) and fixed-size work, as a sample with
//! every channel does.
//!
//! A set is keyed by the channels it leaves out (weight 0, all others weight 1), at most
//! [`SET_KEY_LEN`] of them; the cache holds [`SET_CACHE_LEN`] sets and replaces the one used
//! least recently. A sample whose weights are not all 0 or 1 (down-weighted by screening), or
//! that leaves out more channels, has its equations formed for it alone.

use super::Real;
use super::model::{EkfModel, SetEquations};
use super::state::{CHANNEL_STATE_LEN, WS_WEIGHT};

/// Channel sets a filter keeps the equations of.
pub const SET_CACHE_LEN: usize = 4;
/// Most channels left out by a set kept in the cache.
pub const SET_KEY_LEN: usize = 8;

/// The channels a set leaves out, in increasing order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct SetKey {
    len: usize,
    excluded: [usize; SET_KEY_LEN],
}

impl SetKey {
    /// The key of the weights of a workspace `ws` (entry [`WS_WEIGHT`] of each channel):
    /// `None` when a weight is neither 0 nor 1, or more than [`SET_KEY_LEN`] are 0.
    pub(crate) fn of(ws: &[Real]) -> Option<Self> {
        let mut key = SetKey {
            len: 0,
            excluded: [0; SET_KEY_LEN],
        };
        for (k, e) in ws.chunks_exact(CHANNEL_STATE_LEN).enumerate() {
            let w = e[WS_WEIGHT];
            if w == 1.0 {
                continue;
            }
            if w != 0.0 || key.len == SET_KEY_LEN {
                return None;
            }
            key.excluded[key.len] = k;
            key.len += 1;
        }
        Some(key)
    }
}

/// One kept set: its key, its equations (`None`: the set does not support the filter) and the
/// sample it was last used at.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Slot {
    key: SetKey,
    set: Option<SetEquations>,
    last_used: u64,
}

/// The equations of up to [`SET_CACHE_LEN`] channel sets (fixed size, no allocation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SetCache {
    slots: [Option<Slot>; SET_CACHE_LEN],
}

impl SetCache {
    pub(crate) const EMPTY: SetCache = SetCache {
        slots: [None; SET_CACHE_LEN],
    };

    /// The slot holding `key`, if any.
    #[inline(always)]
    pub(crate) fn find(&self, key: &SetKey) -> Option<usize> {
        self.slots
            .iter()
            .position(|s| s.as_ref().is_some_and(|s| s.key == *key))
    }

    /// The slot of the set of `key` at sample `time`, its equations formed from the weights
    /// `ws` (which are those of `key`) if they are not kept yet.
    #[inline(always)]
    pub(crate) fn slot<B: AsRef<[Real]>>(
        &mut self,
        model: &EkfModel<B>,
        key: &SetKey,
        ws: &[Real],
        time: u64,
    ) -> usize {
        if let Some(i) = self.find(key) {
            if let Some(s) = self.slots[i].as_mut() {
                s.last_used = time;
            }
            return i;
        }
        let set = model
            .gram(|k| ws[k * CHANNEL_STATE_LEN + WS_WEIGHT])
            .map(SetEquations::new);
        self.insert(key, set, time)
    }

    /// Keep the equations `set` of `key` (in the slot used least recently when all are taken);
    /// returns the slot.
    pub(crate) fn insert(&mut self, key: &SetKey, set: Option<SetEquations>, time: u64) -> usize {
        let i = self.find(key).unwrap_or_else(|| {
            let mut best = 0;
            let mut oldest = u64::MAX;
            for (i, s) in self.slots.iter().enumerate() {
                let t = s.as_ref().map_or(0, |s| s.last_used.saturating_add(1));
                if t < oldest {
                    oldest = t;
                    best = i;
                }
            }
            best
        });
        self.slots[i] = Some(Slot {
            key: *key,
            set,
            last_used: time,
        });
        i
    }

    /// The equations in slot `i` (`None` also for a set that does not support the filter).
    pub(crate) fn get(&self, i: usize) -> Option<&SetEquations> {
        self.slots[i].as_ref().and_then(|s| s.set.as_ref())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ws_of(weights: &[Real]) -> [Real; 10 * CHANNEL_STATE_LEN] {
        let mut ws = [0.0; 10 * CHANNEL_STATE_LEN];
        for (k, &w) in weights.iter().enumerate() {
            ws[k * CHANNEL_STATE_LEN + WS_WEIGHT] = w;
        }
        ws
    }

    #[test]
    fn a_key_lists_the_channels_left_out_and_refuses_other_weights() {
        let mut w = [1.0; 10];
        w[3] = 0.0;
        w[7] = 0.0;
        let key = SetKey::of(&ws_of(&w)).unwrap();
        assert_eq!(&key.excluded[..key.len], &[3, 7]);
        assert_eq!(SetKey::of(&ws_of(&[1.0; 10])).unwrap().len, 0);
        w[5] = 0.5;
        assert!(SetKey::of(&ws_of(&w)).is_none());
        let mut many = [0.0; 10];
        many[..10 - SET_KEY_LEN - 1].fill(1.0);
        assert!(SetKey::of(&ws_of(&many)).is_none());
        many[10 - SET_KEY_LEN - 1] = 1.0;
        assert_eq!(SetKey::of(&ws_of(&many)).unwrap().len, SET_KEY_LEN);
    }

    #[test]
    fn the_set_used_least_recently_makes_room() {
        let mut cache = SetCache::EMPTY;
        let keys: [SetKey; SET_CACHE_LEN + 1] = core::array::from_fn(|k| {
            let mut w = [1.0; 10];
            w[k] = 0.0;
            SetKey::of(&ws_of(&w)).unwrap()
        });
        for (t, key) in keys[..SET_CACHE_LEN].iter().enumerate() {
            assert_eq!(cache.insert(key, None, t as u64), t);
        }
        // Slot 0 used again: slot 1 is the oldest now.
        cache.slots[0].as_mut().unwrap().last_used = 10;
        assert_eq!(cache.insert(&keys[SET_CACHE_LEN], None, 11), 1);
        assert_eq!(cache.find(&keys[1]), None);
        assert_eq!(cache.find(&keys[0]), Some(0));
        assert_eq!(cache.find(&keys[SET_CACHE_LEN]), Some(1));
    }
}
