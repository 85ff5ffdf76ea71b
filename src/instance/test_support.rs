//! Instances and log sinks for the unit tests of the instance and the glue.

use std::cell::RefCell;
use std::rc::Rc;

use super::*;

/// One logged line: status, category, message as sent (printf-escaped).
pub type Line = (Status, String, String);

#[derive(Clone, Default)]
pub struct Lines(pub Rc<RefCell<Vec<Line>>>);

impl Lines {
    pub fn take(&self) -> Vec<Line> {
        std::mem::take(&mut *self.0.borrow_mut())
    }

    pub fn messages(&self) -> Vec<String> {
        self.take().into_iter().map(|(_, _, m)| m).collect()
    }

    /// A log sink that appends to these lines.
    pub fn sink(&self) -> Box<dyn LogSink> {
        Box::new(Collect(self.clone()))
    }
}

struct Collect(Lines);

impl LogSink for Collect {
    fn log(&self, status: Status, category: &str, message: &str) {
        self.0
             .0
            .borrow_mut()
            .push((status, category.to_owned(), message.to_owned()));
    }
}

pub fn request(guid: &str) -> Instantiation<'_> {
    Instantiation {
        instance_name: "test",
        interface: Interface::CoSimulation,
        guid,
        resource_location: Some("file:///tmp/phhs%20test/resources/"),
        logging_on: false,
    }
}

pub fn instance() -> (Instance, Lines) {
    let lines = Lines::default();
    let inst =
        Instance::instantiate(&request(description::guid()), lines.sink()).expect("instantiates");
    (inst, lines)
}

pub fn instance_with(request: &Instantiation) -> (Option<Instance>, Lines) {
    let lines = Lines::default();
    let inst = Instance::instantiate(request, lines.sink());
    (inst, lines)
}

/// An instance in step-complete state at time 0 with default parameters.
pub fn initialized() -> (Instance, Lines) {
    let (mut inst, lines) = instance();
    assert_eq!(inst.setup_experiment(0.0, None), Status::Ok);
    assert_eq!(inst.enter_initialization_mode(), Status::Ok);
    assert_eq!(inst.exit_initialization_mode(), Status::Ok);
    (inst, lines)
}
