//! Print the notch events of a log: `cargo run -p agv_replay --example
//! notch_events -- LOG.mcap` (a debugging aid for the notch detector).

use agv_guidance::sonar::notch::events::SonarEvent;
use agv_log::LogReader;
use agv_replay::sink::{FrameRecord, Scene, Sink, SinkError};
use agv_replay::{LogInput, Overrides, Summary, Window, replay};

struct Print;

impl Sink for Print {
    fn begin(&mut self, _: &Scene<'_>) -> Result<(), SinkError> {
        Ok(())
    }

    fn frame(&mut self, r: &FrameRecord<'_>) -> Result<(), SinkError> {
        let t = r.frame.stamp_ns as f64 * 1e-9;
        for s in r.output.datproc.iter().flat_map(|d| d.sensors()) {
            for e in &s.events {
                match e {
                    SonarEvent::NotchAccepted { observation } => {
                        println!(
                            "{t:6.1} {:?} accepted, centre x {:.3}",
                            s.sensor, observation.notch_x_m
                        )
                    }
                    SonarEvent::NotchRejected { x_m, rejection } => {
                        println!("{t:6.1} {:?} rejected at {x_m:.3}: {rejection:?}", s.sensor)
                    }
                    SonarEvent::FrontEdge { x_m, .. } => {
                        println!("{t:6.1} {:?} front edge at {x_m:.3}", s.sensor)
                    }
                    _ => {}
                }
            }
        }
        for e in &r.output.events {
            let text = format!("{e:?}");
            if text.contains("Notch") || text.contains("Refused") || text.contains("Corrected") {
                println!("{t:6.1}   {e:?}");
            }
        }
        Ok(())
    }

    fn end(&mut self, _: &Summary) -> Result<(), SinkError> {
        Ok(())
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args().nth(1).ok_or("usage: notch_events LOG.mcap")?;
    let contents = LogReader::default().read_path(&path)?;
    let input = LogInput::from_records(&path, &contents.records, None)?;
    replay(&input, &Overrides::default(), Window::default(), &mut [&mut Print], &mut |_, _| {})?;
    Ok(())
}
