//! Element counts of received slices, checked before the slice is made. A publisher writes the
//! count of its sample into the sample's header itself, so a hostile or broken one can claim
//! more elements than it loaned; `Sample::payload` would then make a slice over memory beyond
//! the sample. What a publisher can loan is bounded by the `max_slice_len` it declared when it
//! was created (iceoryx2 keeps it in the service's dynamic config, per publisher): every chunk
//! of its data segment holds that many elements. A sample claiming more is refused unread.

use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;
use iceoryx2::service::header::payload_header::PayloadHeader;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;
use iceoryx2::service::port_factory::PortFactory as _;
use std::collections::HashMap;
use std::fmt::Debug;

/// Why a sample was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LengthProblem {
    /// Its count is more than its publisher could loan.
    TooLong { count: u64, bound: u64 },
    /// Its publisher is not (or no longer) listed in the service, so nothing bounds it.
    UnknownPublisher,
}

/// A sample whose count is within bounds: how many elements it holds, and the node of the
/// publisher that sent it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Checked {
    pub len: usize,
    pub node: u128,
}

/// The bounds (and nodes) of a service's publishers, looked up in its dynamic config when a
/// sample of an unknown publisher arrives and kept (publisher ids are never reused), at most
/// [`Bounds::CAPACITY`] of them.
#[derive(Debug, Default)]
pub struct Bounds {
    known: HashMap<u128, (u64, u128)>,
}

impl Bounds {
    /// Publishers remembered; past it the memory starts again from the service's list.
    pub const CAPACITY: usize = 64;

    /// The checked count of `sample`, whose payload may be read once this is `Ok`, and the
    /// node that sent it.
    pub fn check<S, P, U>(
        &mut self,
        factory: &PortFactory<S, [P], U>,
        sample: &Sample<S, [P], U>,
    ) -> Result<Checked, LengthProblem>
    where
        S: Service,
        P: Debug + ZeroCopySend + 'static,
        U: Debug + ZeroCopySend + 'static,
    {
        // The connection's publisher, not the id in the sample's header: the header is the
        // peer's to write, the connection is the subscriber's own.
        let origin = sample.origin().value();
        let count = sample.header().number_of_elements();
        let (bound, node) = match self.known.get(&origin) {
            Some(k) => *k,
            None => {
                if self.known.len() >= Self::CAPACITY {
                    self.known.clear();
                }
                factory.dynamic_config().list_publishers(|d| {
                    self.known.insert(d.publisher_id.value(), (d.max_slice_len as u64, d.node_id.value()));
                    CallbackProgression::Continue
                });
                *self.known.get(&origin).ok_or(LengthProblem::UnknownPublisher)?
            }
        };
        if count > bound {
            return Err(LengthProblem::TooLong { count, bound });
        }
        Ok(Checked { len: count as usize, node })
    }
}

/// Why a frame was set aside.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameProblem {
    /// Unknown pixel format number.
    UnknownPixelFormat,
    /// Zero size, a side above [`crate::MAX_FRAME_SIDE`], a stride below a row or above
    /// [`MAX_STRIDE_PAD`] past it, or a payload shorter than the header says.
    BadSize,
}

/// Most padding a row may have past its pixels.
pub const MAX_STRIDE_PAD: u64 = 4096;

/// Checks a frame header against its payload length (a length already checked against what
/// its publisher could loan, see `gentrack_crate::checked`).
pub fn frame(h: &crate::FrameHeader, payload_len: usize) -> Result<crate::WirePixelFormat, FrameProblem> {
    let fmt = crate::WirePixelFormat::from_u32(h.pixel_format).ok_or(FrameProblem::UnknownPixelFormat)?;
    let bpp = fmt.to_core().bytes_per_pixel() as u64;
    let (w, ht, stride) = (h.width as u64, h.height as u64, h.stride as u64);
    let side = crate::MAX_FRAME_SIDE as u64;
    // Every product here is below 2^14 * 2^14 * 3 + 2^26: no overflow once the sides are capped.
    if w == 0 || ht == 0 || w > side || ht > side || stride < w * bpp || stride > w * bpp + MAX_STRIDE_PAD {
        return Err(FrameProblem::BadSize);
    }
    if (payload_len as u64) < stride * (ht - 1) + w * bpp {
        return Err(FrameProblem::BadSize);
    }
    Ok(fmt)
}

/// Whether the publisher `id` is still connected to the service and its process alive. A
/// publisher killed with SIGKILL stays listed until somebody cleans up after its node; its
/// process being gone says at once that it will send no more.
pub fn publisher_alive<S, P, U>(factory: &PortFactory<S, [P], U>, id: u128) -> bool
where
    S: Service,
    P: Debug + ZeroCopySend + 'static,
    U: Debug + ZeroCopySend + 'static,
{
    let mut alive = false;
    factory.dynamic_config().list_publishers(|d| {
        if d.publisher_id.value() != id {
            return CallbackProgression::Continue;
        }
        alive = match d.node_id.pid::<S>().ok().and_then(|p| rustix::process::Pid::from_raw(p.value())) {
            Some(pid) => rustix::process::test_kill_process(pid) != Err(rustix::io::Errno::SRCH),
            None => true,
        };
        CallbackProgression::Stop
    });
    alive
}

/// Overwrites the element count in a loaned sample's header, as a hostile publisher can: for
/// the tests that forge samples on real services. The count is the third field of iceoryx2's
/// `#[repr(C)]` publish-subscribe header (node id, publisher id, count, payload offset); a test
/// checks that a count written here is the one `number_of_elements` reads.
#[doc(hidden)]
pub fn forge_element_count<S, P, U>(sample: &mut iceoryx2::sample_mut::SampleMut<S, [P], U>, count: u64)
where
    S: Service,
    P: Debug + ZeroCopySend + 'static,
    U: Debug + ZeroCopySend + 'static,
{
    use iceoryx2::service::header::publish_subscribe::Header;
    let at = core::mem::size_of::<Header>() - 2 * core::mem::size_of::<u64>();
    let header = sample.header() as *const Header as *mut u8;
    // SAFETY: the header lies in this process's loaned, writable sample; `at` is the count's
    // offset inside it (pinned by the test below), 8-aligned like the header.
    unsafe { header.add(at).cast::<u64>().write(count) };
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{DetectionListHeader, Services, WireDetection};

    struct Prefix(String);
    impl Drop for Prefix {
        fn drop(&mut self) {
            crate::remove_prefix_files(&self.0);
        }
    }

    #[test]
    fn a_forged_count_is_refused_and_an_honest_one_passes() {
        let p = Prefix(format!("gtw{}chk_", std::process::id()));
        let node = crate::create_node::<ipc::Service>(&p.0).unwrap();
        let svc = Services::open(&node, "cam").unwrap();
        let publisher = svc.detections.publisher_builder().initial_max_slice_len(4).create().unwrap();
        let sub = svc.detections.subscriber_builder().create().unwrap();
        let mut bounds = Bounds::default();
        let mut refused = Vec::new();
        for forged in [None, Some(3), Some(5), Some(u64::MAX)] {
            let s = publisher.loan_slice_uninit(4).unwrap();
            let mut s = s.write_from_fn(|_| WireDetection::default());
            *s.user_header_mut() = DetectionListHeader::default();
            if let Some(c) = forged {
                forge_element_count(&mut s, c);
                assert_eq!(s.header().number_of_elements(), c, "the count's offset in the header");
            }
            s.send().unwrap();
            let got = sub.receive().unwrap().expect("sent");
            match bounds.check(&svc.detections, &got) {
                Ok(c) => {
                    assert_eq!(got.payload().len(), c.len);
                    assert_eq!(c.node, node.id().value());
                    assert_eq!(Some(c.len), forged.map_or(Some(4), |f| (f <= 4).then_some(f as usize)));
                }
                Err(p) => refused.push(p),
            }
        }
        assert_eq!(
            refused,
            [LengthProblem::TooLong { count: 5, bound: 4 }, LengthProblem::TooLong { count: u64::MAX, bound: 4 }]
        );
    }
}
