//! Work buffers that are reused from one step to the next.

/// Makes room in `v` for four times `need` elements (at least
/// [`MIN_ROOM`]) when it has less than `need`: a buffer refilled every step
/// with a varying number of elements (an agent's targets, their worst
/// cases) then grows only when a step needs more than four times what it
/// needed when it last grew, so a run's steady state allocates nothing.
/// Nothing happens when the capacity suffices; the contents are kept.
pub fn reserve_headroom<T>(v: &mut Vec<T>, need: usize) {
    if v.capacity() < need {
        v.reserve_exact((4 * need).max(MIN_ROOM) - v.len());
    }
}

/// [`reserve_headroom`] after a fill: when `v` holds more than half its
/// capacity, room for four times its length. For buffers whose next size
/// is known only once they are filled (a program's rows, a matrix's
/// entries): a later fill then overflows only when it is more than twice
/// the length of the fill that last grew it.
pub fn keep_room<T>(v: &mut Vec<T>) {
    if v.capacity() < 2 * v.len() {
        v.reserve_exact((4 * v.len()).max(MIN_ROOM) - v.len());
    }
}

/// The least room [`reserve_headroom`] and [`keep_room`] make.
pub const MIN_ROOM: usize = 32;

#[cfg(test)]
mod tests {
    use super::{keep_room, reserve_headroom};

    #[test]
    fn room_doubles_only_when_the_need_exceeds_it() {
        let mut v: Vec<u8> = vec![1, 2, 3];
        reserve_headroom(&mut v, 2);
        assert_eq!(v, [1, 2, 3]);
        reserve_headroom(&mut v, 10);
        assert!(v.capacity() >= 40);
        assert_eq!(v, [1, 2, 3]);
        let cap = v.capacity();
        reserve_headroom(&mut v, 40);
        assert_eq!(v.capacity(), cap);
        // after a fill: room once more than half is used
        let mut w: Vec<u8> = Vec::with_capacity(40);
        w.extend(0..20);
        keep_room(&mut w);
        assert_eq!(w.capacity(), 40);
        w.push(20);
        keep_room(&mut w);
        assert!(w.capacity() >= 84);
        assert_eq!(w.len(), 21);
    }
}
