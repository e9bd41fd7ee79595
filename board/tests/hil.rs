//! exploration
use omnislam_board::v4l2::*;
use std::path::Path;
use std::time::{Duration, Instant};
fn main() {
    if std::env::var("OMNISLAM_HIL").is_err() {
        println!("skip");
        return;
    }
    let mut cap = Device::open(Path::new("/dev/video0")).unwrap();
    let mut out = Device::open(Path::new("/dev/video4")).unwrap();
    println!("cap {:?} {:?}", cap.info(), cap.ports().unwrap());
    println!("out {:?} {:?}", out.info(), out.ports().unwrap());
    println!(
        "capfmts {:?}",
        cap.formats()
            .unwrap()
            .iter()
            .map(|f| abi::fourcc_str(f.fourcc).iter().collect::<String>())
            .collect::<Vec<_>>()
    );
    println!(
        "outfmts {:?}",
        out.formats()
            .unwrap()
            .iter()
            .map(|f| abi::fourcc_str(f.fourcc).iter().collect::<String>())
            .collect::<Vec<_>>()
    );
    for c in cap.controls().unwrap() {
        println!(
            "cap ctrl {:#x} {:?} {:?} {}..{} def {}",
            c.id, c.name, c.kind, c.minimum, c.maximum, c.default
        );
    }
    for c in out.controls().unwrap() {
        println!("out ctrl {:#x} {:?} {:?}", c.id, c.name, c.kind);
    }
    cap.select_port_by_name("HDMI").unwrap();
    out.select_port_by_name("HDMI").unwrap();
    let t = cap.dv_timings().unwrap();
    println!(
        "timings {:?}",
        t.iter()
            .map(|t| (t.width(), t.height(), t.interlaced()))
            .collect::<Vec<_>>()
    );
    let small = t
        .iter()
        .filter(|t| t.interlaced() == 0)
        .min_by_key(|t| t.width() * t.height())
        .unwrap();
    cap.set_dv_timings(small).unwrap();
    out.set_dv_timings(small).unwrap();
    println!("cap fps {:?}", cap.frame_interval());
    let fc = cap.set_format(small.width(), small.height(), abi::PIX_FMT_GREY);
    let fo = out.set_format(small.width(), small.height(), abi::PIX_FMT_GREY);
    println!("fmt cap {:?}\n out {:?}", fc, fo);
    cap.set_control_by_name("Loop Video", 1).unwrap();
    cap.set_control_by_name("OSD Text Mode", 2).unwrap();
    println!(
        "bufs {} {}",
        cap.request_buffers(4).unwrap(),
        out.request_buffers(4).unwrap()
    );
    out.stream_on().unwrap();
    cap.stream_on().unwrap();
    let fo = fo.unwrap();
    let t0 = Instant::now();
    let mut k = 0u32;
    let mut n = 0;
    while t0.elapsed() < Duration::from_secs(2) {
        if out.wait(Duration::from_millis(0)).unwrap_or(false) {
            let _ = out.dequeue();
        }
        if let Some(i) = out.free_buffer() {
            let id = (t0.elapsed().as_millis() / 50) as u8;
            let b = out.buffer_mut(i).unwrap();
            for x in b.iter_mut().take(fo.bytesperline as usize * 8) {
                *x = id;
            }
            out.queue(i, fo.sizeimage as usize).unwrap();
            k += 1;
        }
        if cap.wait(Duration::from_millis(5)).unwrap() {
            if let Some(d) = cap.dequeue().unwrap() {
                let b = cap.buffer(d.index).unwrap();
                if n < 60 {
                    println!(
                        "cap seq {} ts {} used {} px {:?} now {}",
                        d.sequence,
                        d.timestamp_ns / 1000000,
                        d.bytes_used,
                        &b[..4],
                        t0.elapsed().as_millis() / 50
                    );
                }
                n += 1;
                cap.queue(d.index, 0).unwrap();
            }
        }
    }
    println!("queued out {k}, captured {n}");
    println!("0 passed, 0 failed");
}
