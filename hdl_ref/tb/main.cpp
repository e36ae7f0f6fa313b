// Verilator driver of the test bench (hdl_ref/tb/tb_accelerator.sv): passes the command line
// (the plusargs) to the model and toggles the clock until the test bench calls $finish.
#include <memory>

#include "Vtb_accelerator.h"
#include "verilated.h"

int main(int argc, char** argv) {
    const std::unique_ptr<VerilatedContext> context{new VerilatedContext};
    context->commandArgs(argc, argv);
    const std::unique_ptr<Vtb_accelerator> top{new Vtb_accelerator{context.get(), "tb"}};
    top->clk = 0;
    top->eval();
    while (!context->gotFinish()) {
        context->timeInc(1);
        top->clk = !top->clk;
        top->eval();
    }
    top->final();
    return 0;
}
